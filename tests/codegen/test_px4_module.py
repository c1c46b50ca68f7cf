"""The generated PX4 module folder: reproducible, complete, well-formed against the stand-in
PX4 API, with parameters PX4's module schema accepts; bad names and failures leave nothing."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from arva_es.codegen import px4
from arva_es import cli
from arva_es.host_sim.controller import STATUS_INPUT_INVALID, STATUS_MODE_SHIFT
from tests.conftest import require_module, require_tool

STANDIN = Path(__file__).resolve().parent.parent / "px4_standin"

#: Parameter units PX4 accepts (validation/module_schema.yaml, PX4/PX4-Autopilot 0ed314e1).
PX4_UNITS = {"%", "Hz", "mAh", "rad", "%/rad", "rad/s", "rad/s^2", "%/rad/s", "rad s^2/m",
             "rad s/m", "bit/s", "B/s", "deg", "deg*1e7", "deg/s", "celcius", "gauss",
             "gauss/s", "mgauss", "mgauss^2", "hPa", "kg", "kg/m^2", "kg m^2", "mm", "m", "m/s",
             "m^2", "m/s^2", "m/s^3", "m/s^2/sqrt(Hz)", "m/s/rad", "Ohm", "V", "us", "ms", "s",
             "S", "A/%", "(m/s^2)^2", "m/m", "tan(rad)^2", "(m/s)^2", "m/rad", "m/s^3/sqrt(Hz)",
             "m/s/sqrt(Hz)", "s/(1000*PWM)", "%m/s", "min", "us/C", "N/(m/s)", "Nm/(rad/s)",
             "Nm", "N"}
MSG_TYPES = {"uint64": "uint64_t", "uint32": "uint32_t", "uint16": "uint16_t", "uint8": "uint8_t",
             "int8": "int8_t", "int32": "int32_t", "float32": "float", "bool": "bool"}


@pytest.fixture(scope="module")
def files(paper_design):
    return px4.render_module(paper_design)


def test_folder_contents(files):
    expected = {"CMakeLists.txt", "Kconfig", "module.yaml", "README.md", "msg/ArvaMeasurement.msg",
                "arva_px4_design.h", "arva_px4_convert.h", "arva_px4_convert.c",
                "arva_search.hpp", "arva_search.cpp", "lib/arva_es.h", "lib/arva_es.c",
                "lib/arva_es_config.h", "lib/arva_es_math.h", "lib/arva_es_math.c"}
    assert set(files) == expected


def test_library_copied_verbatim(files, paper_design):
    from arva_es.codegen.generator import generate_sources
    lib = generate_sources(paper_design)
    assert {f"lib/{k}": v for k, v in lib.items()} == {k: v for k, v in files.items() if k.startswith("lib/")}


def test_cmake_lists_every_source_and_flags(files):
    cmake = files["CMakeLists.txt"]
    assert "MODULE modules__arva_search" in cmake and "MAIN arva_search" in cmake
    assert re.search(r"STACK_MAIN \d+", cmake) and "MODULE_CONFIG" in cmake
    for name in files:
        if name.endswith((".c", ".cpp", ".h", ".hpp")):
            assert re.search(rf"^\s+{re.escape(name)}$", cmake, re.M), name
    assert '"-std=c99;-ffp-contract=off;-fno-math-errno"' in cmake
    assert "CONFIG_MODULES_ARVA_SEARCH=y" in files["README.md"]
    assert "menuconfig MODULES_ARVA_SEARCH" in files["Kconfig"]


def test_preamble_names_config_hash(files, paper_design):
    h = paper_design.config_hash
    for name, text in files.items():
        if not name.startswith("lib/"):
            assert h in "\n".join(text.splitlines()[:12]), name


def test_reproducible_byte_for_byte(paper_design, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    px4.write_module(paper_design, a)
    px4.write_module(paper_design, b)
    fa = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    fb = sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    assert fa == fb and len(fa) == 15
    for rel in fa:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel


def test_design_values_in_header(files, paper_design):
    h = files["arva_px4_design.h"]

    def value(name):
        m = re.search(rf"#define {name} (\S+?)f?u?$", h, re.M)
        assert m, name
        return float(m.group(1))

    assert value("ARVA_PX4_TICK_US") == 4000
    assert value("ARVA_PX4_THRUST_MAX_N") == pytest.approx(4 * 5.84e-6 * 1100**2, rel=1e-7)
    assert value("ARVA_PX4_PLANE_PITCH_RAD") == pytest.approx(0.6162, rel=1e-7)
    assert value("ARVA_PX4_PLANE_ORIGIN_D_M") == pytest.approx(-6.1268, rel=1e-7)
    assert value("ARVA_PX4_ALPHA_MAX") == 20.0
    assert value("ARVA_PX4_LIB_TIMEOUT_S") == pytest.approx(5.0)
    s = px4.px4_torque_per_unit(paper_design)
    assert value("ARVA_PX4_TORQUE_SCALE_Z_NM") == pytest.approx(s[2], rel=1e-7)


def test_status_bits_mirror_the_controller(files):
    h = files["arva_px4_convert.h"]
    assert re.search(r"ARVA_PX4_ES_STATUS_INPUT_INVALID \(1u << (\d+)\)", h).group(1) == \
        str(STATUS_INPUT_INVALID.bit_length() - 1)
    assert f"ARVA_PX4_ES_STATUS_MODE_SHIFT {STATUS_MODE_SHIFT}u" in h


def test_module_yaml_follows_px4_schema(files, paper_design):
    require_module("yaml")
    import yaml
    doc = yaml.safe_load(files["module.yaml"])
    assert doc["module_name"] == "arva_search"
    defs = {}
    for group in doc["parameters"]:
        assert isinstance(group["group"], str)
        defs.update(group["definitions"])
    assert set(defs) == {"ARVA_EN", "ARVA_OUT_MODE", "ARVA_SIG_TOUT", "ARVA_ALPHA_MAX",
                         "ARVA_PLN_N", "ARVA_PLN_E", "ARVA_PLN_D", "ARVA_PLN_ROLL",
                         "ARVA_PLN_PITCH", "ARVA_PLN_YAW"}
    for name, d in defs.items():
        assert re.fullmatch(r"[0-9A-Z_]+", name) and len(name) <= 16, name
        assert d["type"] in ("int32", "float", "boolean", "enum", "bitmask"), name
        assert d["description"]["short"] and d["description"]["long"], name
        assert "default" in d, name
        if "unit" in d:
            assert d["unit"] in PX4_UNITS, (name, d["unit"])
        if "min" in d:
            assert d["min"] <= d["default"] <= d["max"], name
    assert defs["ARVA_SIG_TOUT"]["min"] == pytest.approx(5.0)      # never below the library's
    assert defs["ARVA_ALPHA_MAX"]["default"] == paper_design.es.alpha_max
    assert defs["ARVA_PLN_PITCH"]["default"] == pytest.approx(0.6162)
    assert defs["ARVA_OUT_MODE"]["values"] == {0: "Full control (thrust and torque setpoints)",
                                               1: "Reference only (trajectory setpoint)"}


def _standin_generated(files, out: Path) -> None:
    """What PX4's build generates from the folder: the params enum and the ARVA topic header."""
    import yaml
    doc = yaml.safe_load(files["module.yaml"])
    names = [n for g in doc["parameters"] for n in g["definitions"]]
    (out / "px4_parameters_standin.hpp").write_text(
        "#pragma once\nnamespace px4 { enum class params { " + ", ".join(names) + " }; }\n")
    fields = []
    for line in files["msg/ArvaMeasurement.msg"].splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        typ, rest = line.split(None, 1)
        if "=" in rest:
            continue
        fields.append(f"\t{MSG_TYPES[typ]} {rest.strip()};")
    topics = out / "uORB" / "topics"
    topics.mkdir(parents=True)
    (topics / "arva_measurement.h").write_text(
        "#pragma once\n#include <stdint.h>\n#include <uORB/uORB.h>\nstruct arva_measurement_s {\n"
        + "\n".join(fields) + "\n};\nORB_DECLARE(arva_measurement);\n")


def test_cpp_is_well_formed_against_standin(files, paper_design, tmp_path):
    """g++ -std=c++17 -Wall -Wextra -Werror -fsyntax-only against tests/px4_standin/ (not PX4)."""
    require_tool("g++")
    require_module("yaml")
    folder = tmp_path / "arva_search"
    px4.write_module(paper_design, folder)
    gen = tmp_path / "gen"
    gen.mkdir()
    _standin_generated(files, gen)
    cmd = ["g++", "-std=c++17", "-Wall", "-Wextra", "-Werror", "-fsyntax-only",
           '-DMODULE_NAME="arva_search"', f"-I{gen}", f"-I{STANDIN}", f"-I{folder}",
           f"-I{folder / 'lib'}", str(folder / "arva_search.cpp")]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_cpp_syntax_check_catches_unknown_field(files, paper_design, tmp_path):
    """The check can fail: a field PX4 does not have is rejected."""
    require_tool("g++")
    require_module("yaml")
    folder = tmp_path / "m"
    px4.write_module(paper_design, folder)
    cpp = folder / "arva_search.cpp"
    cpp.write_text(cpp.read_text().replace("reply.can_arm_and_run = can_run;",
                                           "reply.can_arm = can_run;"))
    gen = tmp_path / "gen"
    gen.mkdir()
    _standin_generated(files, gen)
    res = subprocess.run(["g++", "-std=c++17", "-fsyntax-only", '-DMODULE_NAME="m"', f"-I{gen}",
                          f"-I{STANDIN}", f"-I{folder}", f"-I{folder / 'lib'}", str(cpp)],
                         capture_output=True, text=True)
    assert res.returncode != 0 and "can_arm" in res.stderr



def test_cpp_syntax_check_rejects_crtp_module_base(files, paper_design, tmp_path):
    """The stand-in models PX4 main's non-template ModuleBase: the old CRTP form is rejected."""
    require_tool("g++")
    require_module("yaml")
    folder = tmp_path / "m"
    px4.write_module(paper_design, folder)
    hpp = folder / "arva_search.hpp"
    text = hpp.read_text()
    assert "public ModuleBase, public ModuleParams, public px4::ScheduledWorkItem" in text
    hpp.write_text(text.replace("public ModuleBase,", "public ModuleBase<ArvaSearch>,"))
    gen = tmp_path / "gen"
    gen.mkdir()
    _standin_generated(files, gen)
    res = subprocess.run(["g++", "-std=c++17", "-fsyntax-only", '-DMODULE_NAME="m"', f"-I{gen}",
                          f"-I{STANDIN}", f"-I{folder}", f"-I{folder / 'lib'}",
                          str(folder / "arva_search.cpp")], capture_output=True, text=True)
    assert res.returncode != 0 and "ModuleBase" in res.stderr


def test_module_uses_descriptor_api(files):
    """Entry point, spawn and cleanup go through the module's ModuleBase::Descriptor."""
    cpp = files["arva_search.cpp"]
    assert "ModuleBase::Descriptor ArvaSearch::desc{task_spawn, custom_command, print_usage};" in cpp
    assert "return ModuleBase::main(ArvaSearch::desc, argc, argv);" in cpp
    assert "exit_and_cleanup(desc);" in cpp and "desc.task_id = task_id_is_work_queue;" in cpp
    assert "_object" not in cpp and "_task_id" not in cpp
    assert "static Descriptor desc;" in files["arva_search.hpp"]
    readme = files["README.md"]
    assert "v1.17; on PX4 main" not in readme
    for path, commit in px4.PX4_MODULE_API.values():
        assert f"`{path}` at `{commit}`" in readme


def test_convert_source_clean_under_project_warnings(files, tmp_path):
    require_tool("gcc")
    from arva_es.codegen.toolchain import FP_FLAGS, WARNING_FLAGS
    for name in ("arva_px4_convert.c", "arva_px4_convert.h", "arva_px4_design.h"):
        (tmp_path / name).write_text(files[name])
    (tmp_path / "use_design.c").write_text('#include "arva_px4_design.h"\n#include "arva_px4_convert.h"\n'
                                           "float f(void) { return ARVA_PX4_THRUST_MAX_N; }\n")
    for src in ("arva_px4_convert.c", "use_design.c"):
        res = subprocess.run(["gcc", *FP_FLAGS, *WARNING_FLAGS, "-c", str(tmp_path / src), "-o",
                              str(tmp_path / (src + ".o"))], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr


def test_other_name(paper_design):
    files = px4.render_module(paper_design, "search2")
    assert "search2.cpp" in files and "class Search2 :" in files["search2.hpp"]
    assert "extern \"C\" __EXPORT int search2_main" in files["search2.cpp"]
    assert "MODULE modules__search2" in files["CMakeLists.txt"]


@pytest.mark.parametrize("name", ["9lives", "Arva", "arva-search", "", "int", "class",
                                  "a" * 25, "arva search", "_x"])
def test_bad_name_exit_2(name, tmp_path, capsys):
    out = tmp_path / "out"
    rc = cli.main(["px4", "--out", str(out), "--name", name])
    assert rc == 2
    assert "module name" in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_cli_writes_folder(tmp_path, capsys):
    out = tmp_path / "px4" / "arva_search"
    assert cli.main(["px4", "--out", str(out)]) == 0
    assert (out / "arva_search.cpp").is_file() and (out / "lib" / "arva_es.c").is_file()
    assert "wrote 15 files" in capsys.readouterr().out


def test_failure_leaves_previous_folder_intact(paper_design, tmp_path, monkeypatch):
    out = tmp_path / "mod"
    px4.write_module(paper_design, out)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    real_open = open
    count = {"n": 0}

    def failing_open(path, *a, **kw):
        count["n"] += 1
        if count["n"] == 5:
            raise OSError("disk full")
        return real_open(path, *a, **kw)

    monkeypatch.setattr("builtins.open", failing_open)
    with pytest.raises(OSError, match="disk full"):
        px4.write_module(paper_design, out)
    monkeypatch.undo()
    after = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mod"]   # no temporary left behind
