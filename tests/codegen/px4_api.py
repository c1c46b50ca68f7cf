"""Build generated PX4 modules against the real PX4 API snapshot (``shared/px4-api``).

The snapshot holds PX4 main's header closure for ``px4_sitl_default``, every message
definition, PX4's own uORB and parameter generators, its module.yaml validator and the
compile commands PX4's build used for a module under ``src/modules/arva_search/``.  This
helper lays a PX4 tree out in a temporary folder (symlinks to the read-only snapshot, the
generated modules copied in), regenerates the uORB topic headers from PX4's messages plus
the module's own with PX4's generator, generates ``px4_parameters.hpp`` from the module's
``module.yaml`` with PX4's scripts, and compiles each source with PX4's exact command
(``-c``), adding only what the module's ``CMakeLists.txt`` adds per source.

Two files that PX4's ``generate_params.py`` opens are not in the snapshot:
``output_groups_from_timer_config.py`` and ``src/lib/mixer_module/output_functions.yaml``.
They are read only for modules with actuator outputs; this helper supplies empty
stand-ins for them (a module without ``actuator_output`` never reaches them).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

#: The snapshot: ``$ARVA_ES_PX4_API`` or ``shared/px4-api`` beside the checkout.
PX4_API = Path(os.environ.get("ARVA_ES_PX4_API", REPO.parent / "shared" / "px4-api"))

#: Module name the recorded compile commands were made for.
RECORDED_MODULE = "arva_search"


def available() -> bool:
    """True if the snapshot is there (tests require it in CI)."""
    return (PX4_API / "compile_commands.px4_sitl_default.json").is_file()


def tree() -> Path:
    return PX4_API / "tree"


def px4_commit() -> str:
    """The PX4 commit of the snapshot (first word of ``COMMIT``)."""
    return (PX4_API / "COMMIT").read_text().split()[0]


def _run(cmd, cwd=None, env=None) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed ({res.returncode}):\n"
                           f"{res.stdout[-3000:]}\n{res.stderr[-6000:]}")
    return res


def _link_entries(src: Path, dst: Path, skip=()) -> None:
    dst.mkdir(parents=True, exist_ok=True)
    for entry in sorted(src.iterdir()):
        if entry.name not in skip:
            (dst / entry.name).symlink_to(entry)


def layout(root: Path, modules: dict[str, dict[str, str]]) -> Path:
    """A PX4 tree in ``root``: the snapshot by symlink, ``modules`` (name -> files) written
    under ``src/modules/``.  Returns ``root``."""
    t = tree()
    _link_entries(t, root, skip={"src", "build"})
    _link_entries(t / "src", root / "src", skip={"modules"})
    _link_entries(t / "src" / "modules", root / "src" / "modules", skip=set(modules))
    for name, files in modules.items():
        for rel, text in files.items():
            p = root / "src" / "modules" / name / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text)
    build = root / "build" / "px4_sitl_default"
    build.mkdir(parents=True)
    for entry in sorted((t / "build" / "px4_sitl_default").iterdir()):
        if entry.name != "uORB":
            (build / entry.name).symlink_to(entry)
    return root


def message_files(extra: list[Path]) -> list[Path]:
    """PX4's message definitions plus ``extra`` (a module's own replace a same-named one)."""
    names = {p.name for p in extra}
    msg = tree() / "msg"
    base = [p for p in sorted(msg.glob("*.msg")) + sorted((msg / "versioned").glob("*.msg"))
            if p.name not in names]
    return base + list(extra)


def generate_uorb_headers(root: Path, extra_msgs: list[Path]) -> Path:
    """Topic headers of PX4's messages plus ``extra_msgs`` into ``root/build/.../uORB/topics``,
    with PX4's generator called as ``msg/CMakeLists.txt`` calls it."""
    t = tree()
    out = root / "build" / "px4_sitl_default" / "uORB" / "topics"
    out.mkdir(parents=True)
    _run([sys.executable, t / "Tools/msg/px_generate_uorb_topic_files.py", "--headers",
          "-f", *message_files(extra_msgs), "-i", t / "msg", t / "msg" / "versioned",
          "-o", out, "-e", t / "Tools/msg/templates/uorb"], cwd=t / "msg")
    return out


def generate_uorb_sources(root: Path, msgs: list[Path]) -> dict[str, Path]:
    """Topic sources (the ``ORB_DEFINE`` metadata PX4's ``uorb_msgs`` library compiles) of
    ``msgs`` into ``root/build/.../msg/topics_sources``, with PX4's generator; topic -> file."""
    t = tree()
    out = root / "build" / "px4_sitl_default" / "msg" / "topics_sources"
    out.mkdir(parents=True)
    _run([sys.executable, t / "Tools/msg/px_generate_uorb_topic_files.py", "--sources",
          "-f", *msgs, "-i", t / "msg", t / "msg" / "versioned",
          "-o", out, "-e", t / "Tools/msg/templates/uorb"], cwd=t / "msg")
    return {p.stem: p for p in sorted(out.glob("*.cpp")) if p.name != "uORBTopics.cpp"}


def generate_parameter_header(root: Path, module_yamls: list[Path], work: Path) -> Path:
    """``px4_parameters.hpp`` from ``module_yamls`` with PX4's three scripts, as
    ``src/lib/parameters/CMakeLists.txt`` runs them."""
    t = tree()
    tools = work / "Tools" / "module_config"   # generate_params.py locates PX4 by its own path
    tools.mkdir(parents=True)
    shutil.copyfile(t / "Tools/module_config/generate_params.py", tools / "generate_params.py")
    (tools / "output_groups_from_timer_config.py").write_text(
        "def get_timer_groups(*args, **kwargs):\n    raise RuntimeError('no timer config')\n\n"
        "def get_output_groups(*args, **kwargs):\n    raise RuntimeError('no timer config')\n")
    mixer = work / "src" / "lib" / "mixer_module"
    mixer.mkdir(parents=True)
    (mixer / "output_functions.yaml").write_text("functions: {}\n")
    gen = work / "generated_params"
    gen.mkdir()
    _run([sys.executable, tools / "generate_params.py", "--params-file", gen / "module_params.c",
          "--config-files", *module_yamls, "--board", "px4_sitl_default"])
    xml = work / "parameters.xml"
    _run([sys.executable, t / "src/lib/parameters/px_process_params.py", "--src-path", gen,
          "--xml", xml, "--json", work / "parameters.json", "--board", "px4_sitl_default"])
    dest = root / "build" / "px4_sitl_default" / "src" / "lib" / "parameters"
    dest.mkdir(parents=True)
    _run([sys.executable, t / "src/lib/parameters/px_generate_params.py", "--xml", xml,
          "--dest", dest])
    return dest / "px4_parameters.hpp"


def validate_module_yaml(path: Path) -> subprocess.CompletedProcess:
    """PX4's validator on one module.yaml (raises with its output on failure)."""
    t = tree()
    return _run([sys.executable, t / "Tools/validate_yaml.py", "--schema-file",
                 t / "validation/module_schema.yaml", path])


def recorded_commands() -> dict[str, list[str]]:
    """PX4's recorded compile command per source kind: ``cpp``, ``c`` (module glue, no
    per-source options) and ``lib_c`` (a lib/ file as recorded), as argument lists."""
    entries = json.loads((PX4_API / "compile_commands.px4_sitl_default.json").read_text())
    by_file = {Path(e["file"]).as_posix(): shlex.split(e["command"]) for e in entries}
    base = "{ROOT}/src/modules/" + RECORDED_MODULE + "/"
    return {"cpp": by_file[base + RECORDED_MODULE + ".cpp"],
            "c": by_file[base + "arva_px4_convert.c"],
            "lib_c": by_file[base + "lib/arva_es.c"]}


def cmake_source_options(cmake_text: str) -> dict[str, list[str]]:
    """Per-source ``COMPILE_OPTIONS`` of a module's ``set_source_files_properties`` blocks."""
    out = {}
    for files, opts in re.findall(r"set_source_files_properties\((.*?)PROPERTIES\s+COMPILE_OPTIONS\s+"
                                  r"\"([^\"]*)\"\)", cmake_text, flags=re.S):
        for f in files.split():
            out[f] = opts.split(";")
    return out


def cmake_sources(cmake_text: str) -> list[str]:
    """The compiled sources (``.c``/``.cpp``) in a module's ``px4_add_module(... SRCS ...)``."""
    block = re.search(r"SRCS(.*?)(?:MODULE_CONFIG|DEPENDS|\))", cmake_text, flags=re.S).group(1)
    return [f for f in block.split() if f.endswith((".c", ".cpp"))]


def compile_command(root: Path, module: str, source: str, obj: Path,
                    extra: list[str] = ()) -> list[str]:
    """PX4's command for ``src/modules/<module>/<source>`` writing ``obj``.

    The recorded command of the same kind (C++ / C without per-source options) with the
    module name substituted, ``extra`` (the module's per-source options) placed where CMake
    places them (after the target's flags, before ``-o``)."""
    cmd = recorded_commands()["cpp" if source.endswith(".cpp") else "c"]
    out = []
    skip = False
    for arg in cmd:
        if skip:
            skip = False
            continue
        if arg == "-o":
            out += list(extra) + ["-o", str(obj)]
            skip = True
            continue
        if arg == "-c":
            break
        out.append(arg.replace("{ROOT}", str(root))
                   .replace(f"modules/{RECORDED_MODULE}/", f"modules/{module}/")
                   .replace(f'"{RECORDED_MODULE}"', f'"{module}"')
                   .replace(f"PX4_MAIN={RECORDED_MODULE}_app_main", f"PX4_MAIN={module}_app_main"))
    return out + ["-c", str(root / "src" / "modules" / module / source)]


def compile_module(root: Path, module: str, obj_dir: Path) -> list[Path]:
    """Compile every source of ``src/modules/<module>`` with PX4's flags; returns the objects."""
    mdir = root / "src" / "modules" / module
    cmake = (mdir / "CMakeLists.txt").read_text()
    options = cmake_source_options(cmake)
    objects = []
    for src in cmake_sources(cmake):
        obj = obj_dir / module / (src.replace("/", "__") + ".o")
        obj.parent.mkdir(parents=True, exist_ok=True)
        _run(compile_command(root, module, src, obj, options.get(src, [])), cwd=obj_dir)
        objects.append(obj)
    return objects


def undefined_symbols(objects: list[Path], work: Path) -> list[str]:
    """Symbols still undefined after linking ``objects`` into one relocatable object."""
    linked = work / "linked.o"
    _run(["ld", "-r", "-o", linked, *objects])
    res = _run(["nm", "-u", linked])
    return [line.split()[-1] for line in res.stdout.splitlines() if line.strip()]


def cmake_gtest(cmake_text: str) -> tuple[str, list[str]] | None:
    """The module's ``px4_add_unit_gtest``: its source and its extra sources (None: none)."""
    found = re.search(r"px4_add_unit_gtest\(SRC\s+(\S+)(.*?)\)", cmake_text, flags=re.S)
    if not found:
        return None
    extra = re.search(r"EXTRA_SRCS(.*?)(?:INCLUDES|LINKLIBS|COMPILE_FLAGS|$)", found.group(2), flags=re.S)
    return found.group(1), (extra.group(1).split() if extra else [])


def build_gtest(root: Path, module: str, obj_dir: Path) -> Path:
    """The module's gtest as PX4's ``px4_add_unit_gtest`` builds it: its source with PX4's C++
    command plus the declared include folder, its extra sources with PX4's C command plus the
    module's per-source options, linked with googletest (gtest_main); returns the executable."""
    mdir = root / "src" / "modules" / module
    cmake = (mdir / "CMakeLists.txt").read_text()
    declared = cmake_gtest(cmake)
    if declared is None:
        raise RuntimeError(f"{mdir / 'CMakeLists.txt'} declares no px4_add_unit_gtest")
    src, extra_srcs = declared
    options = cmake_source_options(cmake)
    objects = []
    for source, extra in [(src, ["-I", str(mdir / "lib")])] + [(s, options.get(s, [])) for s in extra_srcs]:
        obj = obj_dir / "gtest" / (source.replace("/", "__") + ".o")
        obj.parent.mkdir(parents=True, exist_ok=True)
        _run(compile_command(root, module, source, obj, extra), cwd=obj_dir)
        objects.append(obj)
    exe = obj_dir / "gtest" / "unit-ArvaLibrary"
    _run(["g++", *objects, "-o", exe, "-lgtest_main", "-lgtest", "-pthread"])
    return exe
