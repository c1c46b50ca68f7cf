"""MISRA C:2012 over the generated C (firmware/generated/ and the PX4 module's C glue) with
cppcheck's MISRA addon: every violation is one recorded in firmware/misra-deviations.toml,
and every record still matches what it was written for (firmware/MISRA.md)."""

from __future__ import annotations

import re
import subprocess
import tomllib
from collections import Counter
from pathlib import Path

import pytest

from arva_es.codegen import px4
from tests.conftest import in_ci, require_tool

from ..codegen.helpers import GENERATED

pytestmark = pytest.mark.slow   # cppcheck's MISRA addon over ~4000 lines: several seconds

DEVIATIONS = Path(__file__).resolve().parents[2] / "firmware" / "misra-deviations.toml"
#: The module's C sources and headers (its C++ is outside MISRA C, see firmware/MISRA.md);
#: arva_px4_design.h, included only by the C++, is analysed as a unit of its own.
MODULE_C = ("arva_px4_convert.c", "arva_px4_convert.h", "arva_px4_design.h")
MODULE_UNITS = ("arva_px4_convert.c", "arva_px4_design.h")
LOCATORS = ("functions", "macros", "pattern")
OUTPUT = re.compile(r"^(?P<file>.+):(?P<line>\d+):(?P<col>\d+): misra-c2012-(?P<rule>\d+\.\d+)$")
#: A function definition's first line in the generated style: a declarator at column 0.
FUNC_START = re.compile(r"^(?![#/*{}\s])(?:[\w*]+\s+)+\**(\w+)\s*\((?!.*;\s*$)")


def cppcheck_misra(sources: list[Path], include_dir: Path, exe: str) -> str:
    """cppcheck with the MISRA addon on ``sources`` (C99, a 32-bit ARM target); its report."""
    res = subprocess.run([exe, "--addon=misra", "--std=c99", "--language=c",
                          "--platform=arm32-wchar_t4", "--quiet",
                          "--template={file}:{line}:{column}: {id}", f"-I{include_dir}",
                          *map(str, sources)], capture_output=True, text=True, timeout=300)
    report = res.stdout + res.stderr
    if "Did not find addon" in report:
        msg = f"cppcheck's MISRA addon is not installed: {report.strip()}"
        if in_ci():
            pytest.fail(msg + ": required in CI", pytrace=False)
        pytest.skip(msg)
    assert res.returncode == 0, report
    return report


def parse_report(report: str) -> set[tuple[str, int, str]]:
    """(file name, line, rule) of each violation; anything else cppcheck says is a failure
    (an analysis it gave up on would hide violations)."""
    found = set()
    for line in report.splitlines():
        if not line.strip():
            continue
        m = OUTPUT.match(line.strip())
        assert m, f"cppcheck reported something other than a MISRA violation: {line!r}"
        found.add((Path(m["file"]).name, int(m["line"]), m["rule"]))
    return found


def functions_of(text: str) -> dict[int, str]:
    """Line number -> name of the function whose definition (signature to closing brace at
    column 0) holds it."""
    owner = {}
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        m = FUNC_START.match(lines[i])
        if m and not lines[i].startswith(("typedef", "return")):
            j = i
            while j < len(lines) and lines[j] != "}":
                j += 1
            for k in range(i, min(j, len(lines) - 1) + 1):
                owner[k + 1] = m[1]
            i = j
        i += 1
    return owner


def load_deviations(path: Path = DEVIATIONS) -> list[dict]:
    """The deviation records, each checked for its keys."""
    records = tomllib.loads(path.read_text(encoding="utf-8"))["deviation"]
    for n, r in enumerate(records):
        where = f"{path.name} record {n + 1} ({r.get('rule')} in {r.get('file')})"
        assert {"rule", "file", "count", "reason"} <= r.keys(), where
        assert re.fullmatch(r"\d+\.\d+", r["rule"]), where
        assert len(r["reason"].split()) >= 8, f"{where}: the reason must say why it is safe"
        assert sum(k in r for k in LOCATORS) == 1, f"{where}: one of {LOCATORS}"
        assert set(r) <= {"rule", "file", "count", "reason", *LOCATORS}, where
    return records


def matches(record: dict, line_no: int, line_text: str, owner: str | None) -> bool:
    if "functions" in record:
        return owner in record["functions"]
    if "macros" in record:
        m = re.match(r"#\s*define\s+(\w+)", line_text)
        return bool(m) and m[1] in record["macros"]
    return re.search(record["pattern"], line_text) is not None


def classify(found, texts: dict[str, str], records: list[dict]):
    """Violations no record covers, violations more than one covers, and per record the
    violations it covers."""
    owners = {name: functions_of(t) for name, t in texts.items()}
    covered = [[] for _ in records]
    unrecorded, ambiguous = [], []
    for name, line_no, rule in sorted(found):
        text = texts[name].splitlines()[line_no - 1] if name in texts else ""
        hits = [i for i, r in enumerate(records)
                if r["rule"] == rule and r["file"] == name
                and matches(r, line_no, text, owners.get(name, {}).get(line_no))]
        desc = f"{name}:{line_no} rule {rule} (in {owners.get(name, {}).get(line_no) or 'file scope'}): {text.strip()}"
        if not hits:
            unrecorded.append(desc)
        elif len(hits) > 1:
            ambiguous.append(desc)
        else:
            covered[hits[0]].append(desc)
    return unrecorded, ambiguous, covered


@pytest.fixture(scope="module")
def analysed(default_design, tmp_path_factory):
    """The violations cppcheck finds in firmware/generated/*.c and the module's C glue (of
    the recommended configuration, whose library is the committed one), with the texts of
    the files they are in."""
    exe = require_tool("cppcheck")
    work = tmp_path_factory.mktemp("misra")
    module = px4.render_module(default_design)
    for rel, text in module.items():
        # the module's library is firmware/generated/ (analysed there, once)
        if rel.startswith("lib/"):
            assert text == (GENERATED / rel[4:]).read_text(), rel
    for name in MODULE_C:
        (work / name).write_text(module[name])
    sources = sorted(GENERATED.glob("*.c")) + [work / n for n in MODULE_UNITS]
    found = parse_report(cppcheck_misra(sources, GENERATED, exe))
    texts = {p.name: p.read_text() for p in list(GENERATED.iterdir()) + [work / n for n in MODULE_C]}
    return found, texts


def test_no_unrecorded_violation(analysed):
    found, texts = analysed
    unrecorded, ambiguous, _ = classify(found, texts, load_deviations())
    assert not unrecorded, ("MISRA C:2012 violations not in firmware/misra-deviations.toml "
                            "(fix the template, or record why it is safe):\n  " + "\n  ".join(unrecorded))
    assert not ambiguous, "violations matched by more than one record:\n  " + "\n  ".join(ambiguous)


def test_every_record_matches_what_it_was_written_for(analysed):
    """A record whose count is off is stale (the code was fixed or a new violation hides
    under it): the record is corrected, not the test."""
    found, texts = analysed
    records = load_deviations()
    _, _, covered = classify(found, texts, records)
    wrong = [f"rule {r['rule']} in {r['file']} ({', '.join(r.get('functions', r.get('macros', [r.get('pattern')])))}): "
             f"recorded {r['count']}, found {len(c)}" + "".join(f"\n    {d}" for d in c)
             for r, c in zip(records, covered) if len(c) != r["count"]]
    assert not wrong, "stale deviation records:\n  " + "\n  ".join(wrong)


def test_every_place_is_recorded_once_per_rule():
    """No two records for the same rule and file name the same function or macro."""
    records = load_deviations()
    seen = Counter()
    for r in records:
        for item in r.get("functions", []) + r.get("macros", []):
            seen[(r["rule"], r["file"], item)] += 1
    assert [k for k, n in seen.items() if n > 1] == []


def test_function_locator():
    text = ("static int32_t f(int32_t x)\n{\n    return x;\n}\n\n"
            "ARVA_ES_HOT uint32_t g(const float v[3],\n                      uint32_t b)\n{\n"
            "    if (b) {\n        return 1u;\n    }\n    return 0u;\n}\n"
            "uint32_t h(void);\nstatic const float t[2] = {1.0f, 2.0f};\n")
    owner = functions_of(text)
    assert [owner.get(n) for n in (1, 3, 4, 5, 6, 7, 10, 13, 14, 15)] == \
        ["f", "f", "f", None, "g", "g", "g", "g", None, None]


def test_a_new_violation_is_caught(analysed):
    """The check can fail: a violation of a rule no record names (21.3, the heap) in a
    function with records for other rules is reported."""
    found, texts = analysed
    records = load_deviations()
    name, line_no, _ = next(v for v in sorted(found) if v[0] == "arva_es.c")
    before, _, _ = classify(found, texts, records)
    after, _, _ = classify(set(found) | {(name, line_no, "21.3")}, texts, records)
    assert [d for d in after if d not in before] == [d for d in after if "rule 21.3" in d]
    assert len(after) == len(before) + 1
