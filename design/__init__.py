"""Design pipeline: one TOML configuration to every discrete-time constant, checked.

Use :func:`load_config` then :func:`compute_design`; the resulting :class:`Design` is what
code generation, the host simulator and the PX4 module consume.
"""

from .config import DEFAULT_CONFIG_PATH, PAPER_CONFIG_PATH, Config, ConfigError, load_config, parse_config
from .design import Design, compute_design

__all__ = ["DEFAULT_CONFIG_PATH", "PAPER_CONFIG_PATH", "Config", "ConfigError", "Design",
           "compute_design", "load_config", "parse_config"]
