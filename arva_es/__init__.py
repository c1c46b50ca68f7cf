"""arva-es: an extremum-seeking ARVA search design to float32 flight firmware.

One import package, with one subpackage per stage of the one-way data flow::

    arva_es.design -> arva_es.codegen -> arva_es.firmware -> arva_es.host_sim

``arva_es.cli`` is the command-line application on top; ``arva_es.configs`` holds the
default configuration as package data.  In a source checkout the subpackages live in the
top-level folders ``design/``, ``codegen/``, ``firmware/`` and ``host_sim/`` (mapped by
``pyproject.toml``).
"""

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("arva-es")
except _metadata.PackageNotFoundError:  # pragma: no cover - not installed
    __version__ = "0+unknown"
