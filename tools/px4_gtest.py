#!/usr/bin/env python3
"""Build and run the PX4 module's gtest with the compile commands of a PX4 build.

PX4 runs ``px4_add_unit_gtest`` targets in its test configuration (``make tests``,
``px4_sitl_test``), whose configure step fetches googletest and fuzztest from the network.
This tool builds the same test offline from a finished ``px4_sitl_default`` build: the test
source with the module's recorded C++ command plus the folder the CMake declaration includes,
each library source with its own recorded command (PX4's flags and the module's per-source
options, as the flown module got them), linked with the system's googletest (``libgtest-dev``).

    tools/px4_gtest.py --build PX4_DIR/build/px4_sitl_default --module-dir MODULE_DIR \
        [--sources DIR] [--mutate-check]

``--sources`` compiles another copy of the module (e.g. one regenerated after a retune) with
the commands the build recorded for ``--module-dir``.

``--mutate-check`` also builds the test once more with one generated constant changed by hand
(ARVA_ES_ROLL_GT times 1.001, in a copy of the library) and requires that it fails.  Exit 0
when the test passes (and, with ``--mutate-check``, the mutated build fails).
"""

from __future__ import annotations

import argparse
import json
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

TEST_SOURCE = "ArvaLibraryTest.cpp"
MUTATED_CONSTANT = "ARVA_ES_ROLL_GT"


def _replace_output(cmd: list[str], source: Path, obj: Path, extra: list[str]) -> list[str]:
    """``cmd`` with its ``-o`` and ``-c`` arguments replaced (``extra`` before ``-o``)."""
    out, skip = [], False
    for arg in cmd:
        if skip:
            skip = False
            continue
        if arg in ("-o", "-c"):
            skip = True
            continue
        out.append(arg)
    return out + list(extra) + ["-o", str(obj), "-c", str(source)]


def module_commands(build: Path, module_dir: Path) -> dict[str, list[str]]:
    """The recorded command of every source of ``module_dir`` (relative path -> arguments)."""
    entries = json.loads((build / "compile_commands.json").read_text())
    module_dir = module_dir.resolve()
    out = {}
    for e in entries:
        path = Path(e["file"]).resolve()
        if module_dir in path.parents:
            out[path.relative_to(module_dir).as_posix()] = shlex.split(e["command"])
    if not out:
        raise SystemExit(f"px4_gtest: {build}/compile_commands.json has no source of {module_dir}")
    return out


def build_and_run(build: Path, module_dir: Path, work: Path, source_dir: Path | None = None):
    """Compile and link the gtest; ``source_dir`` (default ``module_dir``) holds the sources
    compiled (a copy, for the mutation check).  Returns the finished process."""
    source_dir = source_dir or module_dir
    commands = module_commands(build, module_dir)
    cmake = (source_dir / "CMakeLists.txt").read_text()
    decl = re.search(r"px4_add_unit_gtest\(SRC\s+(\S+)\s+EXTRA_SRCS(.*?)INCLUDES", cmake, flags=re.S)
    if not decl:
        raise SystemExit(f"px4_gtest: {module_dir}/CMakeLists.txt declares no px4_add_unit_gtest")
    test_src, lib_srcs = decl.group(1), decl.group(2).split()
    cpp = next(cmd for rel, cmd in sorted(commands.items()) if rel.endswith(".cpp"))
    objects = []
    for rel, cmd, extra in [(test_src, cpp, ["-I", str(source_dir / "lib")])] + \
            [(s, commands[s], []) for s in lib_srcs]:
        obj = work / (rel.replace("/", "__") + ".o")
        res = subprocess.run(_replace_output(cmd, source_dir / rel, obj, extra), cwd=build,
                             capture_output=True, text=True)
        if res.returncode != 0:
            raise SystemExit(f"px4_gtest: compiling {rel} failed:\n{res.stderr[-4000:]}")
        objects.append(str(obj))
    exe = work / "unit-ArvaLibrary"
    res = subprocess.run(["g++", *objects, "-o", str(exe), "-lgtest_main", "-lgtest", "-pthread"],
                         capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"px4_gtest: link failed (libgtest-dev installed?):\n{res.stderr[-4000:]}")
    return subprocess.run([str(exe)], capture_output=True, text=True, timeout=300)


def mutated_copy(module_dir: Path, dest: Path) -> Path:
    """A copy of the module folder with :data:`MUTATED_CONSTANT` times 1.001 in the library."""
    shutil.copytree(module_dir, dest)
    cfg = dest / "lib" / "arva_es_config.h"
    text = cfg.read_text()
    found = re.search(rf"(#define {MUTATED_CONSTANT} \(\(arva_es_real_t\))(\S+)f\)", text)
    if not found:
        raise SystemExit(f"px4_gtest: {MUTATED_CONSTANT} not found in {cfg}")
    cfg.write_text(text.replace(found.group(0), f"{found.group(1)}{float(found.group(2)) * 1.001:.8e}f)", 1))
    return dest


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", type=Path, required=True, help="PX4 build folder (px4_sitl_default)")
    ap.add_argument("--module-dir", type=Path, required=True, help="the generated module folder")
    ap.add_argument("--sources", type=Path, default=None,
                    help="module folder to compile (default: --module-dir) with --module-dir's commands")
    ap.add_argument("--mutate-check", action="store_true",
                    help="also require that a hand-changed constant makes the test fail")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="px4-gtest-") as tmp:
        work = Path(tmp)
        (work / "real").mkdir()
        sources = args.sources or args.module_dir
        res = build_and_run(args.build, args.module_dir, work / "real", source_dir=sources)
        tail = [line for line in res.stdout.splitlines() if line.startswith("[  ")][-3:]
        print("px4_gtest: " + ("passed" if res.returncode == 0 else "FAILED") + " | " + " | ".join(tail))
        if res.returncode != 0:
            print(res.stdout[-4000:], file=sys.stderr)
            return 1
        if args.mutate_check:
            (work / "mutated").mkdir()
            src = mutated_copy(sources, work / "module-mutated")
            res = build_and_run(args.build, args.module_dir, work / "mutated", source_dir=src)
            first = next((line.strip() for line in res.stdout.splitlines() if "output word" in line), "")
            if res.returncode == 0:
                print(f"px4_gtest: the test still passes with {MUTATED_CONSTANT} changed by hand", file=sys.stderr)
                return 1
            print(f"px4_gtest: with {MUTATED_CONSTANT} x 1.001 the test fails as it must: {first}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
