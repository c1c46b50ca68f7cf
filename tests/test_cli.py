"""The command line: one module per command, one parser built from their list, defaults shown."""

from __future__ import annotations

import argparse
import subprocess
import sys
from importlib import metadata

import pytest

from arva_es import cli, commands


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def test_the_parser_has_one_subcommand_per_command_module():
    subs = _subparsers(cli.build_parser())
    assert list(subs) == list(commands.NAMES)
    for name in commands.NAMES:
        module = commands.load(name)
        assert module.__name__ == f"arva_es.commands.{name.replace('-', '_')}"
        assert callable(module.add_arguments) and callable(module.run) and module.HELP


def test_version_is_the_package_metadata(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"arva-es {metadata.version('arva-es')}"


@pytest.mark.parametrize("name", commands.NAMES)
def test_help_shows_every_default(name):
    sub = _subparsers(cli.build_parser())[name]
    text = " ".join(sub.format_help().split())
    for action in sub._actions:
        if action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            continue
        assert f"(default: {action.default})" in text or "default" in (action.help or ""), \
            (name, action.option_strings)


def test_help_of_a_command_names_its_default_values():
    text = " ".join(_subparsers(cli.build_parser())["sim"].format_help().split())
    assert "--duration S flight length, s (default: 600.0)" in text
    assert "(default: out/sim)" in text and "(default: default, the recommended configuration" in text


def test_every_command_that_takes_a_configuration_defaults_to_the_recommended_one():
    """Without --config a command designs, generates, flies or tunes configs/default.toml;
    replay's what-if (--config) is off unless asked for, and campaign's None is the default's
    (or, resuming, the campaign's own)."""
    from arva_es.design.config import DEFAULT_CONFIG_PATH, find_config
    parsers = _subparsers(cli.build_parser())
    takes = {name for name, sub in parsers.items()
             if any("--config" in a.option_strings for a in sub._actions)}
    assert takes >= {"design", "generate", "sim", "compare", "firmware-metrics", "px4", "run",
                     "campaign", "tune", "replay"}
    for name in sorted(takes - {"replay"}):
        default = parsers[name].get_default("config")
        assert find_config(default).read_bytes() == DEFAULT_CONFIG_PATH.read_bytes(), name
    assert parsers["replay"].get_default("config") is None


def test_the_console_module_runs_and_exits_2_on_an_unknown_option():
    proc = subprocess.run([sys.executable, "-m", "arva_es.cli", "design", "--no-such-option"],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "--no-such-option" in proc.stderr
