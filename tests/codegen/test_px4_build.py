"""The generated PX4 modules against the real PX4 API (``shared/px4-api``, PX4 main).

uORB headers regenerated with the module's message by PX4's generator, the parameter header
generated from module.yaml by PX4's scripts, module.yaml checked by PX4's validator, every
source compiled with PX4's exact flags (``-c``) and the objects linked with the library, and
the library compiled with PX4's flags giving the same bits as the SIL build.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from arva_es.codegen import px4
from tests.codegen import px4_api
from tests.conftest import in_ci, require_module, require_tool

pytestmark = pytest.mark.slow   # a PX4 tree, PX4's generators, a dozen PX4 compiles

MODULE = px4.DEFAULT_NAME
SIM = MODULE + px4.SIM_SUFFIX


def _require_api():
    for tool in ("gcc", "g++", "ld", "nm"):
        require_tool(tool)
    for mod in ("em", "genmsg", "yaml", "cerberus", "jinja2"):
        require_module(mod)
    if not px4_api.available():
        msg = (f"PX4 API snapshot not found at {px4_api.PX4_API}: place the project's px4-api folder "
               "beside the checkout (../shared/px4-api) or set ARVA_ES_PX4_API to it (README, \"PX4\")")
        if in_ci():
            pytest.fail(msg + ": required in CI", pytrace=False)
        pytest.skip(msg)


@pytest.fixture(scope="module")
def build(paper_design, tmp_path_factory):
    """The modules laid into a PX4 tree, headers generated, every source compiled."""
    _require_api()
    work = tmp_path_factory.mktemp("px4")
    root = work / "root"
    files = {MODULE: px4.render_module(paper_design), SIM: px4.render_sim_receiver(paper_design)}
    px4_api.layout(root, files)
    mdir = root / "src" / "modules" / MODULE
    topics = px4_api.generate_uorb_headers(root, [mdir / "msg" / m for m in px4.MESSAGES])
    params = px4_api.generate_parameter_header(root, [mdir / "module.yaml"], work / "params")
    objects = {m: px4_api.compile_module(root, m, work / "obj") for m in files}
    topic_sources = px4_api.generate_uorb_sources(root, [mdir / "msg" / m for m in px4.MESSAGES])
    return {"work": work, "root": root, "files": files, "topics": topics, "params": params,
            "objects": objects, "topic_sources": topic_sources}


def test_snapshot_is_the_supported_commit():
    _require_api()
    assert px4_api.px4_commit() == px4.PX4_COMMIT
    for topic, path in px4.PX4_MESSAGES.items():
        assert (px4_api.tree() / path).is_file(), (topic, path)


def test_topic_header_regenerated_from_the_module_message(build):
    header = (build["topics"] / "arva_measurement.h").read_text()
    assert "struct __EXPORT arva_measurement_s" in header
    for field in ("uint64_t timestamp;", "uint64_t timestamp_sample;", "float field_strength;",
                  "bool valid;"):
        assert field in header
    assert (build["topics"] / "setpoint_config.h").is_file()


def test_localisation_messages_through_px4_generator(build):
    """The sample hand-off and the dig point: PX4's generator accepts them, the structs have
    the fields the module fills, the phases are the library's modes + 1, the hand-off is queued."""
    from arva_es.codegen.layout import MODE_DIG, MODE_HOLD, MODE_SEEK, MODE_STRIP

    sample = (build["topics"] / "arva_locate_sample.h").read_text()
    for field in ("uint64_t timestamp_sample;", "uint32_t sequence;", "uint16_t flight;",
                  "float position[3];", "float field_strength;"):
        assert field in sample, field
    dig = (build["topics"] / "arva_dig_point.h").read_text()
    for field in ("uint64_t timestamp;", "uint64_t timestamp_fit;", "bool valid;", "uint32_t cycle;",
                  "float transmitter[3];", "float dig_point[3];", "float depth;",
                  "float confidence_radius;", "float residual;", "uint8_t phase;",
                  "uint16_t samples_missed;", "uint16_t flight;", "float dig_plane[2];"):
        assert field in dig, field
    status = (build["topics"] / "arva_search_status.h").read_text()
    for field in ("uint64_t timestamp;", "uint8_t phase;", "uint32_t status;", "float reference[3];",
                  "float reference_plane[2];", "float dig_target_plane[2];", "uint8_t dig_input;",
                  "uint32_t dig_input_cycle;", "uint8_t output_mode;"):
        assert field in status, field
    for header in (dig, status):
        phases = {n: int(v) for n, v in re.findall(r"PHASE_(\w+) = (\d+);", header)}
        assert phases == {"INACTIVE": 0, "STRIP": 1 + MODE_STRIP, "SEEK": 1 + MODE_SEEK,
                          "HOLD": 1 + MODE_HOLD, "DIG": 1 + MODE_DIG}
    inputs = {n: int(v) for n, v in re.findall(r"DIG_INPUT_(\w+) = (\d+);", status)}
    assert inputs == {name: value for name, value, _ in px4.DIG_INPUTS}
    assert inputs == {"NONE": 0, "FIT": 1, "STALE": 2}
    queue = {name: int(re.search(r"ORB_DEFINE\(\w+, struct \w+, \d+, \d+u, [^,]+, (\d+)\);",
                                 src.read_text()).group(1))
             for name, src in build["topic_sources"].items()}
    assert queue == {"arva_measurement": 1, "arva_locate_sample": px4.LOCATE_QUEUE_LENGTH,
                     "arva_dig_point": 1, "arva_search_status": 1, "arva_tick": px4.TICK_QUEUE_LENGTH}
    # every field the module writes exists in the generated struct
    cpp = build["files"][MODULE][MODULE + "_locate.cpp"] + build["files"][MODULE][MODULE + ".cpp"]
    for var, header in (("msg", dig), ("sample", sample), ("status", status)):
        for field in set(re.findall(rf"\b{var}\.(\w+)(?:\[i\])? =", cpp)):
            assert re.search(rf"\b{field}(\[\d+\])?;", header), (var, field)


def test_tick_message_through_px4_generator(build):
    """PX4's generator lays arva_tick out with every word of the library's input and output
    structs (codegen/layout.py), of the C type the library has, and the module's copies name
    fields that exist."""
    from arva_es.codegen.layout import C_TYPES, INPUT_FIELDS, OUTPUT_FIELDS

    header = (build["topics"] / "arva_tick.h").read_text()
    assert "struct __EXPORT arva_tick_s" in header
    for field in ("uint64_t timestamp;", "uint32_t config_id;", "uint32_t tick;"):
        assert field in header, field
    for prefix, fields in (("in_", INPUT_FIELDS), ("out_", OUTPUT_FIELDS)):
        for f in fields:
            decl = f"{C_TYPES[f.kind]} {prefix}{f.declarator};"
            assert decl in header, decl
    cpp = build["files"][MODULE][MODULE + ".cpp"]
    for field in set(re.findall(r"\btick\.(\w+)(?:\[\d\])? =", cpp)):
        assert re.search(rf"\b{field}(\[\d+\])?;", header), field


def test_module_yaml_passes_px4_validator(build, tmp_path):
    px4_api.validate_module_yaml(build["root"] / "src" / "modules" / MODULE / "module.yaml")
    bad = build["files"][MODULE]["module.yaml"].replace("type: float", "type: real", 1)
    (tmp_path / "module.yaml").write_text(bad)
    with pytest.raises(RuntimeError):
        px4_api.validate_module_yaml(tmp_path / "module.yaml")


def test_parameter_header_from_module_yaml(build):
    import yaml
    doc = yaml.safe_load(build["files"][MODULE]["module.yaml"])
    names = [n for g in doc["parameters"] for n in g["definitions"]]
    hpp = build["params"].read_text()
    for name in names:
        assert re.search(rf"\b{name}\b", hpp), name


def test_every_source_compiled_with_px4_flags(build):
    for module, objects in build["objects"].items():
        cmake = build["files"][module]["CMakeLists.txt"]
        srcs = px4_api.cmake_sources(cmake)
        assert len(objects) == len(srcs) and all(o.stat().st_size > 0 for o in objects)
    assert set(px4_api.cmake_sources(build["files"][MODULE]["CMakeLists.txt"])) == {
        f for f in build["files"][MODULE] if f.endswith((".c", ".cpp"))}
    cmd = px4_api.compile_command(build["root"], MODULE, "lib/arva_es.c", Path("x.o"),
                                  list(px4.LIB_COMPILE_OPTIONS))
    # PX4's global flags are there, and the library's IEEE flags come after them
    assert cmd.index("-fno-signed-zeros") < cmd.index("-fsigned-zeros")
    assert cmd.index("-freciprocal-math") < cmd.index("-fno-reciprocal-math")
    assert cmd.index("-fno-trapping-math") < cmd.index("-ftrapping-math")
    assert "-Werror" in cmd and "-Wfatal-errors" in cmd and "-c" in cmd and "-fsyntax-only" not in cmd


def test_module_links_with_its_library(build):
    """Every arva_es_* / arva_px4_* reference of the module resolves (C linkage from C++)."""
    objects = build["objects"][MODULE]
    undefined = px4_api.undefined_symbols(objects, build["work"])
    assert not [s for s in undefined if "arva_es" in s or "arva_px4" in s]
    assert "arva_es_tick" in subprocess.run(["nm", "--defined-only", str(objects[0].parent / "lib__arva_es.c.o")],
                                            capture_output=True, text=True).stdout
    # the localisation: its unit and its work item are in, and the controller's calls into
    # the work item (start, stop, set_phase inlined, print_status) resolve
    cls = px4.class_name(MODULE) + "Locate"
    for name, symbols in (("lib__arva_es_locate.c.o", ("arva_es_locate_push", "arva_es_locate_step")),
                          (MODULE + "_locate.cpp.o", (f"{cls}::Run()", f"{cls}::start()"))):
        defined = subprocess.run(["nm", "-C", "--defined-only", str(objects[0].parent / name)],
                                 capture_output=True, text=True).stdout
        assert all(sym in defined for sym in symbols), name
    assert f"{cls}::start()" in subprocess.run(["nm", "-C", "-u", str(objects[0].parent / (MODULE + ".cpp.o"))],
                                               capture_output=True, text=True).stdout
    assert not [s for s in undefined if cls in s]
    # the only ARVA symbols left are the topics' metadata, defined by PX4's uorb_msgs library
    assert sorted(s for s in undefined if "arva" in s) == [
        "__orb_arva_dig_point", "__orb_arva_locate_sample", "__orb_arva_measurement",
        "__orb_arva_search_status", "__orb_arva_tick"]


def test_missing_extern_c_guards_are_caught_by_the_link(build, tmp_path):
    """Without the guards the C++ module references mangled names that no object defines."""
    root = build["root"]
    lib = root / "src" / "modules" / MODULE / "lib"
    saved = {n: (lib / n).read_text() for n in ("arva_es.h", "arva_es_math.h")}
    guard = re.compile(r'#ifdef __cplusplus\n(extern "C" \{|\})\n#endif\n')
    try:
        for name, text in saved.items():
            (lib / name).write_text(guard.sub("", text))
        obj = tmp_path / "module.o"
        px4_api._run(px4_api.compile_command(root, MODULE, MODULE + ".cpp", obj), cwd=tmp_path)
    finally:
        for name, text in saved.items():
            (lib / name).write_text(text)
    others = [o for o in build["objects"][MODULE] if not o.name.startswith(MODULE + ".cpp")]
    undefined = px4_api.undefined_symbols([obj, *others], tmp_path)
    assert any(s.startswith("_Z") and "arva_es_tick" in s for s in undefined)


def test_removed_px4_api_does_not_compile(build, tmp_path):
    """The real headers reject PX4 API that is gone (vehicle_control_mode.source_id; a stand-in could not)."""
    root = build["root"]
    cpp = root / "src" / "modules" / MODULE / (MODULE + ".cpp")
    text = cpp.read_text()
    try:
        cpp.write_text(text.replace("config.should_apply = true;",
                                    "config.should_apply = true;\n\tvehicle_control_mode_s old{};\n"
                                    "\told.source_id = 0;", 1))
        with pytest.raises(RuntimeError, match="source_id"):
            px4_api._run(px4_api.compile_command(root, MODULE, MODULE + ".cpp", tmp_path / "x.o"),
                         cwd=tmp_path)
    finally:
        cpp.write_text(text)


def test_setpoint_config_fields_used_exist_in_px4(build):
    """Full control: the fields and constants the module sends and checks are PX4 main's."""
    cfg = (build["topics"] / "setpoint_config.h").read_text()
    reply = (build["topics"] / "setpoint_config_reply.h").read_text()
    mode = (build["topics"] / "vehicle_control_mode.h").read_text()
    cpp = build["files"][MODULE][MODULE + ".cpp"]
    for field in re.findall(r"\bconfig\.(\w+) =", cpp):
        assert re.search(rf"\b{field};", cfg), field
    for const in re.findall(r"setpoint_config_s::(\w+)", cpp):
        assert re.search(rf"\b{const}\s*=", cfg), const
    for const in re.findall(r"setpoint_config_reply_s::(\w+)", cpp):
        assert re.search(rf"\b{const}\s*=", reply), const
    for field in re.findall(r"\breply\.(source_id|type|result)\b", cpp):
        assert re.search(rf"\b{field};", reply), field
    for flag in set(re.findall(r"_control_mode\.(flag_\w+)", cpp)):
        assert re.search(rf"\bbool {flag};", mode), flag
    assert {"flag_control_allocation_enabled", "flag_control_rates_enabled",
            "flag_control_attitude_enabled", "flag_control_position_enabled"} <= set(
        re.findall(r"_control_mode\.(flag_\w+)", cpp))


def _px4_built_extension(build, name: str, options: list[str]):
    """The library compiled with PX4's C command plus ``options``, wrapped as the SIL is."""
    import cffi
    from arva_es.host_sim.controllers import sil

    out = build["work"] / name
    out.mkdir()
    objects = []
    for src in ("lib/arva_es.c", "lib/arva_es_math.c", "lib/arva_es_locate.c"):
        obj = out / (Path(src).stem + ".o")
        px4_api._run(px4_api.compile_command(build["root"], MODULE, src, obj, options), cwd=out)
        objects.append(str(obj))
    ffi = cffi.FFI()
    headers = {n: build["files"][MODULE]["lib/" + n]
               for n in ("arva_es.h", "arva_es_math.h", "arva_es_locate.h")}
    ffi.cdef(sil.cdef(headers) + sil.locate_cdef(headers))
    mod_name = f"_arva_es_px4_{name}"
    ffi.set_source(mod_name, '#include "arva_es.h"\n#include "arva_es_locate.h"\n',
                   include_dirs=[str(build["root"] / "src" / "modules" / MODULE / "lib")],
                   extra_objects=objects)
    so = ffi.compile(tmpdir=str(out), verbose=False)
    loader = importlib.machinery.ExtensionFileLoader(mod_name, so)
    spec = importlib.util.spec_from_file_location(mod_name, so, loader=loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def test_library_with_px4_flags_gives_the_sil_bits(build, paper_design):
    """PX4's global flags + the module's per-source options: bit for bit the host SIL build,
    over every path of the controller and over a closed-loop flight."""
    from arva_es.host_sim.flights.compare import compare_closed_loop, compare_sequences, synthetic_inputs
    from arva_es.host_sim.controllers.sil import SILController

    module = _px4_built_extension(build, "ieee", list(px4.LIB_COMPILE_OPTIONS))
    px4_ctrl = SILController(paper_design, module=module)
    px4_ctrl.name = "px4-flags"
    result = compare_sequences(synthetic_inputs(paper_design, 6500),
                               [SILController(paper_design), px4_ctrl])
    assert result.ok, result.as_dict()
    result = compare_closed_loop(paper_design, [SILController(paper_design), px4_ctrl], 20.0)
    assert result.ok, result.as_dict()


def test_localisation_with_px4_flags_gives_the_sil_bits(build, paper_design):
    """arva_es_locate.c compiled with PX4's global flags + the module's per-source options:
    every return value, state word and estimate equal to the host SIL build's after every
    push and work step, over a search that fills the ring, archives and publishes several
    fits (with rejected samples on the way)."""
    import numpy as np
    from arva_es.codegen.locate import ESTIMATE_DTYPE, STEP_BITS
    from arva_es.host_sim.controllers.locate_sil import LocateSIL
    from tests.host_sim.locate_helpers import samples, search_path

    module = _px4_built_extension(build, "locate", list(px4.LIB_COMPILE_OPTIONS))
    geo = paper_design.geometry
    pos, field = samples(paper_design, geo.victim_plane, geo.moment_dir_ned,
                         search_path(geo.victim_plane[:2], geo.start_plane[:2], 30, 50), seed=3)
    field[[5, 41]] = [np.nan, np.inf]
    pos[17, 1] = np.nan
    units = [LocateSIL(paper_design), LocateSIL(paper_design, module=module)]
    ests = [np.zeros((), ESTIMATE_DTYPE) for _ in units]
    published = 0
    for i, (p, h) in enumerate(zip(pos, field)):
        assert units[0].push(p, h) == units[1].push(p, h), i
        for j in range(25):
            bits = [u.step(e) for u, e in zip(units, ests)]
            assert bits[0] == bits[1], (i, j, bits)
            assert units[0].state().tobytes() == units[1].state().tobytes(), (i, j)
            if bits[0] & (1 << STEP_BITS["PUBLISHED"]):
                published += 1
                assert ests[0].tobytes() == ests[1].tobytes(), (i, j)
    assert published >= 2


def test_sim_receiver_dipole_matches_host_sim(build, paper_design, tmp_path):
    """The receiver simulator's field, compiled with PX4's flags, is host_sim's dipole model."""
    import numpy as np
    from arva_es.host_sim.plant.receiver import ArvaSensor

    cpp = build["files"][SIM][SIM + ".cpp"]
    body = cpp[cpp.index("double ArvaSearchSim::measure"):cpp.index("void ArvaSearchSim::Run()")]
    consts = "\n".join(line.strip() for line in cpp.splitlines() if "static constexpr double" in line)
    uniform = cpp[cpp.index("double ArvaSearchSim::uniform()"):cpp.index("double ArvaSearchSim::measure")]
    probe = tmp_path / "probe.cpp"
    probe.write_text(
        "#include <math.h>\n#include <stdint.h>\n#include <stdio.h>\n"
        "struct ArvaSearchSim {\n" + consts + "\nuint64_t _rng{" + str(px4.sim_receiver_spec(paper_design).seed)
        + "u};\ndouble uniform();\ndouble measure(const double p_ned[3]);\n};\n"
        + uniform + body +
        "int main(void) { ArvaSearchSim s; const double p[][3] = {{0, 0, -6}, {20, 30, -14}, {24, 34, -16}};\n"
        "for (int i = 0; i < 3; ++i) printf(\"%.17g\\n\", s.measure(p[i])); return 0; }\n")
    exe = tmp_path / "probe"
    px4_api._run(["g++", "-std=gnu++17", "-O2", "-o", exe, probe])
    got = [float(x) for x in px4_api._run([exe]).stdout.split()]
    sensor = ArvaSensor(paper_design, np.random.default_rng(0))
    noise = paper_design.config.sim.arva_noise_max + float(np.linalg.norm(paper_design.config.sim.arva_bias))
    for p, h in zip([(0, 0, -6), (20, 30, -14), (24, 34, -16)], got):
        exact = float(np.linalg.norm(sensor.field(np.array(p, float))))
        assert abs(h - exact) <= noise * (1 + 1e-9), (p, h, exact)
        assert h != exact                           # the EMI is there
