"""The documentation agrees with the tree and the command line, and speaks of the product.

The README is a user's guide: short, its "Where things are" table names every package of the
tree (and nothing that is not there), its commands table names every subcommand of
``arva-es`` (and nothing else).  Outside ``docs/results/`` (the dated measurement records,
which name the commit they were measured at) no file names a commit, an issue number, or how
and on which computer the project was developed.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
SELF = Path(__file__).resolve().relative_to(ROOT).as_posix()

#: Files where commits may be named: the dated measurement records.
EXEMPT_PREFIXES = ("docs/results/",)


# --- the README ---------------------------------------------------------------------------

def _section(text: str, heading: str) -> str:
    """The body of the ``## heading`` section of a markdown text (up to the next ``## ``)."""
    m = re.search(rf"^## {re.escape(heading)}\n(.*?)(?=^## |\Z)", text, re.M | re.S)
    assert m, f"README has no section '## {heading}'"
    return m.group(1)


def _first_cells(section: str) -> list[str]:
    """The backticked first cell of every table row of a section."""
    return re.findall(r"^\| `([^`]+)` \|", section, re.M)


def test_readme_is_at_most_300_lines():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 300, f"README.md has {len(lines)} lines"


def test_readme_gives_the_two_commands_on_its_first_screen():
    head = "\n".join(README.read_text(encoding="utf-8").splitlines()[:60])
    for command in ("python3 -m venv .venv && . .venv/bin/activate",
                    "python3 -m pip install -e . && arva-es run",
                    "bash .ci/install && python3 -m pytest -q"):
        assert f"```\n{command}\n```" in head, command


def _listed_paths() -> list[str]:
    return _first_cells(_section(README.read_text(encoding="utf-8"), "Where things are"))


def _package_folders() -> set[str]:
    """Every folder of the tree that is a Python package (tests excepted: they mirror them)."""
    found = set()
    for init in ROOT.rglob("__init__.py"):
        rel = init.parent.relative_to(ROOT).as_posix()
        top = rel.split("/")[0]
        if top.startswith(".") or top in ("tests", "build", "dist") or ".egg-info" in rel \
                or "site-packages" in rel:
            continue
        found.add(rel + "/")
    return found


def test_where_things_are_names_only_existing_paths():
    listed = _listed_paths()
    assert listed, "the 'Where things are' table is empty"
    missing = [p for p in listed if not (ROOT / p).exists()]
    assert not missing, f"README 'Where things are' lists paths that do not exist: {missing}"


def test_where_things_are_names_every_package():
    listed = set(_listed_paths())
    unlisted = sorted(_package_folders() - listed)
    assert not unlisted, f"README 'Where things are' does not list the packages {unlisted}"


def test_where_things_are_lists_host_sim_in_layer_order():
    """The README lists host_sim's sub-packages lowest layer first, as they may import."""
    from tests.host_sim.test_layering import LAYERS
    listed = [p.split("/")[1] for p in _listed_paths() if re.fullmatch(r"host_sim/\w+/", p)]
    assert listed == list(LAYERS), listed


def _subcommands() -> set[str]:
    from arva_es import cli
    parser = cli.build_parser()
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert len(actions) == 1, "arva-es has one level of subcommands"
    return set(actions[0].choices)


def test_commands_table_matches_the_command_line():
    rows = _first_cells(_section(README.read_text(encoding="utf-8"), "Commands"))
    listed = {m.group(1) for r in rows if (m := re.match(r"arva-es ([a-z][a-z0-9-]*)", r))}
    actual = _subcommands()
    assert listed == actual, (f"README commands table: missing {sorted(actual - listed)}, "
                              f"not commands {sorted(listed - actual)}")


# --- what the repository says about itself --------------------------------------------------

#: Issue references: "issue 13", "issues 10 and 11", "(#10)", "#10" in prose.
ISSUE_PATTERNS = (
    re.compile(r"\bissues? #?\d+", re.I),
    re.compile(r"\(#\d+\b|\b(?:see|in|of|from|by|for|per|and|item|issue|PR|pull) #\d+\b", re.I),
)

#: Words about how the project was developed and on which computer.  Each pattern is narrow
#: enough to leave legitimate text alone: pytest's scope="session", PX4's work queue, a
#: lead-lag filter, a helper function, a state machine, a benchmark estimate "on 2 cores".
DEVELOPMENT_PATTERNS = (
    re.compile(r"(?<!scope=\")(?<!scope=')\bsessions?\b", re.I),
    re.compile(r"\bagents?\b", re.I),
    re.compile(r"\banother helper\b|\bhelpers? (?:session|agent)s?\b|\bthe helpers?'s?\b", re.I),
    re.compile(r"\bthis (?:machine|computer|host|box)\b", re.I),
    re.compile(r"/work/"),
    re.compile(r"\bload(?: average)?(?: of)? \d", re.I),
    re.compile(r"\bthe lead\b(?![- ](?:lag|time|angle))|\blead's\b", re.I),
    re.compile(r"(?<!runs )\bon (?:the )?(?:shared )?(?:2|two) (?:shared )?cores\b", re.I),
    re.compile(r"\b(?:shared|busy) (?:2|two)[- ]cores?\b|\b(?:2|two)-core machine\b", re.I),
)

#: A commit named in words, whether or not this clone has it.
COMMIT_WORDS = re.compile(r"\b(?:main|commit|since) `?([0-9a-f]{7,40})\b")
HEX = re.compile(r"(?<![0-9A-Za-z_.])([0-9a-f]{7,40})(?![0-9A-Za-z_])")


def known_commits(candidates: set[str], cwd: Path = ROOT) -> set[str]:
    """The candidates (hex strings) that name a commit of the repository at ``cwd``."""
    if not candidates:
        return set()
    order = sorted(candidates)
    out = subprocess.run(["git", "cat-file", "--batch-check"], cwd=cwd, check=True,
                         input="".join(f"{c}^{{commit}}\n" for c in order),
                         capture_output=True, text=True).stdout.splitlines()
    return {c for c, line in zip(order, out) if line.split()[1:2] == ["commit"]}


def findings(text: str, commits=known_commits) -> list[str]:
    """Every offending phrase of ``text``: commits, issue numbers, words about development.

    ``commits`` maps a set of hex strings to those that are commits (git by default).
    """
    found = [m.group(0) for p in ISSUE_PATTERNS + DEVELOPMENT_PATTERNS for m in p.finditer(text)]
    found += [m.group(0) for m in COMMIT_WORDS.finditer(text)]
    hexes = {m.group(1) for m in HEX.finditer(text)}
    found += sorted(commits(hexes))
    return found


def _tracked_text_files() -> dict[str, str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    names = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True,
                           capture_output=True).stdout.decode().split("\0")
    files = {}
    for name in filter(None, names):
        if name == SELF or name.startswith(EXEMPT_PREFIXES) or not (ROOT / name).is_file():
            continue
        try:
            files[name] = (ROOT / name).read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue                      # a binary file
    return files


def test_the_checker_flags_planted_examples():
    head = subprocess.run(["git", "rev-parse", "--short=9", "HEAD"], cwd=ROOT,
                          capture_output=True, text=True)
    planted = ["fixed by issue 13", "issues 10 and 11", "see (#10) for why", "as asked in #12",
               "measured on main 5a0aa29", "since c2acb0f", "in the last session",
               "beside another agent's campaigns", "measured on this machine",
               "kept in /work/camp-lead/c1000", "at load 3.5", "load average 1.2",
               "the lead's 1000-run campaign", "on the shared 2 cores", "busy 2-core machine"]
    if head.returncode == 0:
        planted.append(f"as of {head.stdout.strip()}")
    for text in planted:
        assert findings(text), f"not flagged: {text!r}"


def test_the_checker_leaves_legitimate_text_alone():
    legitimate = ['@pytest.fixture(scope="session")', "on PX4's lp_default work queue",
                  "a lead-lag compensator", "lead time", "a helper function", "the mission state machine",
                  "1000 runs on 2 cores: 230 s", "#define ARVA_ES_N 4", "#include <math.h>", "movs r0,#1", "bkpt #0",
                  "0x3f800000u", "PX4 main from `bb59c637cd74` (2026-08-13)", "seed 2026",
                  "1.0e-6 > 6.4e-7", "the issue of a dig point", "100 ES steps"]
    for text in legitimate:
        assert not findings(text, commits=lambda c: set()), f"flagged: {text!r}"


def test_nothing_names_commits_issues_or_how_it_was_developed():
    files = _tracked_text_files()
    hexes = {m.group(1) for text in files.values() for m in HEX.finditer(text)}
    commits = known_commits(hexes)
    bad = {}
    for name, text in files.items():
        for lineno, line in enumerate(text.splitlines(), 1):
            hits = findings(line, commits=lambda c: c & commits)
            if hits:
                bad.setdefault(name, []).append(f"{lineno}: {', '.join(hits)}")
    assert not bad, "outside docs/results/:\n" + "\n".join(
        f"{name}\n  " + "\n  ".join(lines) for name, lines in sorted(bad.items()))
