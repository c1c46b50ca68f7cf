"""The generated PX4 module folder: reproducible, complete, parameters as intended, bad names
and failures leave nothing.  Building it against the real PX4 API: test_px4_build.py."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from arva_es.codegen import px4
from arva_es import cli
from arva_es.host_sim.controllers.protocol import STATUS_INPUT_INVALID, STATUS_MODE_SHIFT
from tests.conftest import require_module, require_tool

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
                "msg/ArvaLocateSample.msg", "msg/ArvaDigPoint.msg", "msg/ArvaSearchStatus.msg",
                "msg/ArvaTick.msg", "logging/logger_topics.txt", "logging/logger_topics_replay.txt",
                "arva_px4_design.h", "arva_px4_convert.h", "arva_px4_convert.c",
                "arva_search.hpp", "arva_search.cpp", "arva_search_locate.hpp", "arva_search_locate.cpp", "lib/arva_es.h", "lib/arva_es.c",
                "lib/arva_es_config.h", "lib/arva_es_math.h", "lib/arva_es_math.c",
                "lib/arva_es_locate.h", "lib/arva_es_locate.c"}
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
    assert ('"-std=c99;-ffp-contract=off;-fno-math-errno;-fsigned-zeros;-ftrapping-math;'
            '-fno-reciprocal-math"') in cmake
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
    assert fa == fb and len(fa) == 25
    for rel in fa:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel


def test_design_values_in_header(files, paper_design):
    h = files["arva_px4_design.h"]

    def value(name):
        m = re.search(rf"#define {name} (\S+?)f?u?(?: /\* \S+ \*/)?$", h, re.M)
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
    assert re.search(r"ARVA_PX4_ES_STATUS_INPUT_INVALID \(\(uint32_t\)1u << (\d+)\)", h).group(1) == \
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
    assert set(defs) == {"ARVA_EN", "ARVA_OUT_MODE", "ARVA_SIG_TOUT", "ARVA_MIN_HGT", "ARVA_ALPHA_MAX",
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
    # a verification parameter offers the configuration's own range, not a single value
    assert (defs["ARVA_ALPHA_MAX"]["min"], defs["ARVA_ALPHA_MAX"]["max"]) == (0.01, 1000.0)
    # the module is started at boot only when ARVA_EN is set
    assert defs["ARVA_EN"].get("reboot_required") is True
    assert [n for n, d in defs.items() if d.get("reboot_required")] == ["ARVA_EN"]
    assert defs["ARVA_PLN_PITCH"]["default"] == pytest.approx(0.6162)
    assert defs["ARVA_OUT_MODE"]["values"] == {0: "Full control (thrust and torque setpoints)",
                                               1: "Reference only (trajectory setpoint)"}


def test_fault_injection_commands_are_compiled_into_sitl_builds_only(files):
    """``locate stop`` silences the localisation, ``stall`` stops the controller's work item:
    test faults, absent from a flight build (the stall's effect in Run() included)."""
    src = files["arva_search.cpp"]
    guarded = re.findall(r"#if defined\(CONFIG_ARCH_BOARD_PX4_SITL\)\n(.*?)#(?:else|endif)", src, re.S)
    assert len(guarded) == 3, "the stall in Run(), the commands' handler and their usage lines are each guarded"
    assert "_stall_requested.load()" in guarded[0] and "unregister_triggers();" in guarded[0]
    assert 'strcmp(argv[1], "stop")' in guarded[1] and "_locate.stop()" in guarded[1]
    assert 'strcmp(argv[0], "stall")' in guarded[1] and "_stall_requested.store(true)" in guarded[1]
    assert 'PRINT_MODULE_USAGE_COMMAND_DESCR("locate"' in guarded[2]
    assert 'PRINT_MODULE_USAGE_COMMAND_DESCR("stall"' in guarded[2]
    outside = src
    for block in guarded:
        outside = outside.replace(block, "")
    assert 'strcmp(argv[1], "stop")' not in outside and '"locate"' not in outside
    assert '"stall"' not in outside and "_stall_requested.load()" not in outside


def test_module_uses_descriptor_api(files):
    """Entry point, spawn and cleanup go through the module's ModuleBase::Descriptor."""
    cpp = files["arva_search.cpp"]
    assert "ModuleBase::Descriptor ArvaSearch::desc{task_spawn, custom_command, print_usage};" in cpp
    assert "return ModuleBase::main(ArvaSearch::desc, argc, argv);" in cpp
    assert "exit_and_cleanup(desc);" in cpp and "desc.task_id = task_id_is_work_queue;" in cpp
    assert "_object" not in cpp and "_task_id" not in cpp
    assert "static Descriptor desc;" in files["arva_search.hpp"]
    readme = files["README.md"]
    assert px4.SUPPORTED_PX4 in " ".join(readme.split())
    assert "stand-in" not in readme and "config_control_setpoints` |" not in readme


def test_readme_names_only_what_an_installed_package_has(files):
    """The wheel ships no tools/: the README says where the SITL check lives, each time."""
    import re
    text = " ".join(files["README.md"].split())
    mentions = list(re.finditer(r"tools/\S+", text))
    assert mentions
    for m in mentions:
        around = text[max(0, m.start() - 120):m.end() + 120]
        assert "source repository" in around and "does not ship" in around, around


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
    written = [p for p in out.rglob("*") if p.is_file()]
    assert f"wrote {len(written)} files" in capsys.readouterr().out
    # the command writes the module's gtest with its host vectors
    assert (out / "ArvaLibraryTest.cpp").is_file() and (out / "arva_test_vectors.h").is_file()
    assert sorted(p.name for p in out.parent.iterdir()) == ["arva_search"]


def test_cli_sim_receiver_writes_second_folder(tmp_path, capsys):
    out = tmp_path / "px4" / "arva_search"
    assert cli.main(["px4", "--out", str(out), "--sim-receiver"]) == 0
    sim = tmp_path / "px4" / "arva_search_sim"
    assert sorted(p.name for p in sim.iterdir()) == ["CMakeLists.txt", "Kconfig", "arva_search_sim.cpp"]
    assert "receiver simulator arva_search_sim" in capsys.readouterr().out


def test_sim_receiver_name_too_long_exit_2(tmp_path, capsys):
    out = tmp_path / "m"
    assert cli.main(["px4", "--out", str(out), "--name", "a" * 22, "--sim-receiver"]) == 2
    assert "module name" in capsys.readouterr().err and not out.exists()


def test_message_comment_has_no_table_separator(files):
    """PX4's message docs are Markdown tables built from the comments: a '|' breaks them."""
    for name in px4.MESSAGES:
        assert "|" not in files["msg/" + name], name


def test_localisation_runs_on_its_own_low_priority_work_item(files, paper_design):
    """The fit never runs on the controller's work queue: the controller only publishes the
    queued samples and writes the phase; the work item owns the unit's state."""
    cpp, hpp = files["arva_search.cpp"], files["arva_search.hpp"]
    loc = files["arva_search_locate.cpp"]
    assert "arva_es_locate_" not in cpp + hpp
    assert "px4::wq_configurations::nav_and_controllers" in cpp and "px4::wq_configurations::lp_default" in loc
    assert loc.count("arva_es_locate_step(") == 1 and loc.count("arva_es_locate_push(") == 1
    assert "ScheduleOnInterval(ARVA_PX4_LOCATE_PERIOD_US)" in loc
    period = 1_000_000 // paper_design.config.locate.work_hz
    assert f"#define ARVA_PX4_LOCATE_PERIOD_US {period}u" in files["arva_px4_design.h"]
    # in Search the samples the controller accepted, with the position of this tick in its
    # mission frame (less its shift); outside it (controller idle, or stopping on this tick)
    # every valid sample of an armed flight
    run = cpp[cpp.index("case ARVA_PX4_RUN:"):cpp.index("int ArvaSearch::task_spawn")]
    accepted = run[run.index("if (output.status & ARVA_ES_STATUS_ARVA_ACCEPTED) {"):]
    accepted = accepted[:accepted.index("publish_locate_sample(now, position, input.field_strength);")]
    assert "position[i] = input.pos_ned_m[i] - output.nav_shift_ned_m[i];" in accepted
    assert "arva_es_tick(&_state, &input, &output);" in run
    assert "input.pos_ned_m[i] = converted.pos_ned_m[i];" in run
    # the estimator's reset words reach the library's input
    for word in ("xy_reset_counter", "delta_xy_m[0]", "delta_xy_m[1]", "z_reset_counter", "delta_z_m"):
        assert f"input.{word} = converted.{word};" in run
    for word, field in (("delta_xy[0]", "delta_xy[0]"), ("xy_reset_counter", "xy_reset_counter"),
                      ("delta_z", "delta_z"), ("z_reset_counter", "z_reset_counter")):
        assert f"estimate.{word} = _local_position.{field};" in cpp
    idle = cpp[cpp.index("case ARVA_PX4_IDLE:"):cpp.index("case ARVA_PX4_START:")]
    assert idle.count("if (armed && _arva_pending) {") == 2 and idle.count("publish_locate_sample(") == 2
    assert idle.count("_arva_pending = false;") == 2   # handed on at once outside the mode
    assert cpp.count("publish_locate_sample(") == 4   # the definition and the three calls
    # the work item is the last member: destroyed (and its run waited out) before the rest
    assert hpp.rstrip().endswith("ArvaSearchLocate _locate{};\n};")
    assert f"ORB_QUEUE_LENGTH = {px4.LOCATE_QUEUE_LENGTH}" in files["msg/ArvaLocateSample.msg"]


def test_setpoint_config_api_of_px4_main(files):
    """The removed API is gone; setpoint_config is sent on activation and confirmed."""
    cpp, hpp = files["arva_search.cpp"], files["arva_search.hpp"]
    assert "config_control_setpoints" not in cpp + hpp and "source_id" not in hpp
    start = cpp[cpp.index("case ARVA_PX4_START:"):cpp.index("case ARVA_PX4_RUN:")]
    assert "send_setpoint_config(now);" in start and "_config_replied = false;" in start
    assert "setpoint_config_s::TYPE_THRUST_AND_TORQUE" in cpp and "setpoint_config_s::TYPE_TRAJECTORY" in cpp
    assert "_active_output == OutputMode::FULL_CONTROL && confirmed" in cpp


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


def _msg_fields(text: str) -> list[tuple[str, str]]:
    """(type, name) of a .msg file's fields, constants and comments left out."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line and "=" not in line:
            out.append(tuple(line.split()[:2]))
    return out


def test_tick_message_is_the_library_layout(files, paper_design):
    """arva_tick holds every input and output word of codegen/layout.py, with its C type and
    count, and the module copies each of them on every tick, right after arva_es_tick."""
    from arva_es.codegen.layout import INPUT_FIELDS, OUTPUT_FIELDS

    kinds = {"f32": "float32", "i32": "int32", "u32": "uint32"}
    want = [("uint64", "timestamp"), ("uint32", "config_id"), ("uint32", "tick")]
    for prefix, fields in (("in_", INPUT_FIELDS), ("out_", OUTPUT_FIELDS)):
        want += [(kinds[f.kind] + ("" if f.count == 1 else f"[{f.count}]"), prefix + f.name) for f in fields]
    assert _msg_fields(files["msg/ArvaTick.msg"]) == want
    assert f"ORB_QUEUE_LENGTH = {px4.TICK_QUEUE_LENGTH}" in files["msg/ArvaTick.msg"]
    cpp = files["arva_search.cpp"]
    body = cpp[cpp.index("::publish_tick("):]
    body = body[:body.index("\n}\n")]
    for prefix, src, fields in (("in_", "input", INPUT_FIELDS), ("out_", "output", OUTPUT_FIELDS)):
        for f in fields:
            for i in range(f.count):
                idx = "" if f.count == 1 else f"[{i}]"
                assert f"tick.{prefix}{f.name}{idx} = {src}.{f.name}{idx};" in body, (f.name, i)
    assert body.count(" = input.") + body.count(" = output.") == sum(
        f.count for f in INPUT_FIELDS + OUTPUT_FIELDS)
    assert f"CONFIG_ID = {px4.config_id(paper_design)}u" in files["arva_search.hpp"]
    assert f"{px4.config_id(paper_design):08x}" == paper_design.config_hash[:8]
    run = cpp[cpp.index("::Run()"):]
    assert re.search(r"arva_es_tick\(&_state, &input, &output\);\s+publish_tick\(now, input, output\);"
                     r"\s+_tick\+\+;", run)
    assert re.search(r"case ARVA_PX4_START:\s+arva_es_reset\(&_state\);\s+_tick = 0;", run)
    init = cpp[cpp.index("::init()"):cpp.index("::update_parameters(")]
    assert init.index("_tick_pub.advertise();") < init.index("ScheduleOnInterval(")


def test_logger_topic_lists(files):
    """Both profiles name every topic of the module's messages; the replay profile logs every
    tick, the flight profile one every TICK_LOG_MS; every line fits PX4's 80-byte line buffer."""
    topics = {re.sub(r"(?<!^)(?=[A-Z])", "_", m[:-4]).lower() for m in px4.MESSAGES}
    assert px4.TICK_TOPIC in topics
    for name, tick_ms in (("logger_topics.txt", px4.TICK_LOG_MS), ("logger_topics_replay.txt", 0)):
        text = files["logging/" + name]
        lines = text.splitlines()
        assert all(len(line) < 80 for line in lines), name
        entries = dict(line.split() for line in lines if not line.startswith("#"))
        assert set(entries) == topics, name
        assert entries[px4.TICK_TOPIC] == str(tick_ms)
        assert all(v == "0" for k, v in entries.items() if k != px4.TICK_TOPIC)
    assert px4.TICK_LOG_MS > 0


def _function(src: str, signature: str) -> str:
    """The body of the function whose definition starts with ``signature``."""
    body = src[src.index(signature):]
    return body[:body.index("\n}\n")]


def test_threads_outside_and_inside_the_mode(files):
    """Outside the mode nothing runs at the tick rate (callbacks and a slow interval); in the
    mode the ticks are driven by the local position (reference only) or the gyro (full
    control, on rate_ctrl), and paced on the samples' timestamp_sample."""
    cpp, hpp = files["arva_search.cpp"], files["arva_search.hpp"]
    design = files["arva_px4_design.h"]
    assert f"#define ARVA_PX4_IDLE_US {1_000_000 // px4.IDLE_HZ}u" in design
    assert "ScheduleOnInterval(ARVA_PX4_TICK_US" not in cpp          # no 250 Hz timer at all
    assert "register_triggers();" in _function(cpp, "bool ArvaSearch::init()")
    triggers = _function(cpp, "void ArvaSearch::register_triggers()")
    assert "ScheduleOnInterval(ARVA_PX4_IDLE_US);" in triggers
    untriggers = _function(cpp, "void ArvaSearch::unregister_triggers()")
    assert "ScheduleClear();" in untriggers
    for sub in ("_arming_check_request_sub", "_vehicle_status_sub", "_arva_sub",
                "_local_position_sub", "_angular_velocity_sub"):
        assert f"uORB::SubscriptionCallbackWorkItem {sub}{{this" in hpp
        assert f"{sub}.unregisterCallback();" in untriggers
    for sub in ("_arming_check_request_sub", "_vehicle_status_sub", "_arva_sub"):
        assert f"\t{sub}.registerCallback();" in triggers
    # the ticks' topics only with their driver (outside the mode _driver is NONE)
    assert "if (_driver == Driver::LOCAL_POSITION) {\n\t\t_local_position_sub.registerCallback();" in triggers
    assert "} else if (_driver == Driver::ANGULAR_VELOCITY) {\n\t\t_angular_velocity_sub.registerCallback();" in triggers
    assert "Driver _driver{Driver::NONE};" in hpp
    driver = _function(cpp, "void ArvaSearch::set_driver(")
    assert "_local_position_sub.registerCallback();" in driver
    assert "_angular_velocity_sub.registerCallback();" in driver
    assert "px4::wq_configurations::rate_ctrl" in driver and "ChangeWorkQueue(" in driver
    # the move: every trigger off first, the new queue's first run the only one scheduled, and
    # it registers them again
    move = driver[driver.index("if (rate_ctrl != _on_rate_ctrl) {"):]
    move = move[:move.index("return;")]
    assert move.index("unregister_triggers();") < move.index("ChangeWorkQueue(") < move.index("ScheduleNow();")
    assert "registerCallback" not in move and "ScheduleOnInterval" not in move
    run = _function(cpp, "void ArvaSearch::Run()")
    assert "if (!_triggers_registered) {\n\t\tregister_triggers();" in run
    assert run.rstrip().endswith("set_driver(driver); // last: it may move the work item to another queue")
    start = run[run.index("case ARVA_PX4_START:"):run.index("case ARVA_PX4_RUN:")]
    # both output modes tick on the gyro (fresh rates each tick); only full control on rate_ctrl
    assert "driver = Driver::ANGULAR_VELOCITY;" in start and "tick(" not in start
    assert ("const bool rate_ctrl = driver == Driver::ANGULAR_VELOCITY && _active_output == OutputMode::FULL_CONTROL;"
            in _function(cpp, "void ArvaSearch::set_driver("))
    stop = run[run.index("case ARVA_PX4_STOP:"):run.index("case ARVA_PX4_START:")]
    assert "driver = Driver::NONE;" in stop
    ticking = run[run.index("case ARVA_PX4_RUN:"):]
    assert "arva_px4_pace(&_pacer, gyro ? _angular_velocity.timestamp_sample" in ticking
    assert ": _local_position.timestamp_sample, ARVA_PX4_TICK_US" in ticking
    assert "gyro ? 1u : ARVA_PX4_MAX_TICKS_PER_SAMPLE" in ticking
    assert run.count("tick(now, converted, ") == 1
    for topic, field in (("lpos", "_local_position"), ("att", "_attitude"), ("rates", "_angular_velocity")):
        assert f"estimate.{topic}_timestamp_us = {field}.timestamp_sample;" in run


def test_no_printing_or_logging_on_the_controller_thread(files):
    """Every message is posted to the localisation's work item (lp_default), which says it."""
    cpp, loc = files["arva_search.cpp"], files["arva_search_locate.cpp"]
    thread = cpp[cpp.index("void ArvaSearch::update_parameters("):cpp.index("int ArvaSearch::task_spawn(")]
    for call in ("PX4_INFO", "PX4_WARN", "PX4_ERR", "PX4_DEBUG", "printf", "mavlink_log", "events::send"):
        assert call not in thread, call
    assert "mavlink_log" not in files["arva_search.hpp"]
    posted = set(re.findall(r"_locate\.post\((?:[^;]*?)(ARVA_PX4_NOTICE_\w+)", thread))
    posted |= set(re.findall(r"\? (ARVA_PX4_NOTICE_\w+)", thread))
    posted |= set(re.findall(r": (ARVA_PX4_NOTICE_\w+)", thread))
    declared = set(re.findall(r"static constexpr uint32_t (ARVA_PX4_NOTICE_\w+)", files["arva_search_locate.hpp"]))
    said = set(re.findall(r"notices & (ARVA_PX4_NOTICE_\w+)", _function(loc, "void ArvaSearchLocate::say(")))
    assert posted == declared == said
    values = re.findall(r"ARVA_PX4_NOTICE_\w+ = 1u << (\d+);", files["arva_search_locate.hpp"])
    assert sorted(map(int, values)) == list(range(len(declared)))   # one bit each
    assert "say(_notices.fetch_and(0u), phase);" in _function(loc, "void ArvaSearchLocate::Run()")


def test_watchdog_and_stop_hand_the_vehicle_back(files):
    """The ticks beat a heartbeat the localisation's item watches (Hold once they stop, once per
    stall); `stop` in the mode asks for Hold and flies on until the switch or the wait ends."""
    cpp, loc = files["arva_search.cpp"], files["arva_search_locate.cpp"]
    design = files["arva_px4_design.h"]
    assert f"#define ARVA_PX4_TICK_WATCHDOG_US {px4.TICK_WATCHDOG_US}u" in design
    assert f"#define ARVA_PX4_HOLD_WAIT_US {px4.HOLD_WAIT_US}u" in design
    assert f"#define ARVA_PX4_SETPOINT_TIMEOUT_MS {px4.SETPOINT_TIMEOUT_MS}u" in design
    assert "config.timeout_ms = ARVA_PX4_SETPOINT_TIMEOUT_MS;" in cpp
    tick = _function(cpp, "void ArvaSearch::tick(")
    assert re.search(r"_tick\+\+;\s+_locate\.heartbeat\(now\);", tick)
    assert "_locate.heartbeat(0);" in cpp[cpp.index("case ARVA_PX4_STOP:"):cpp.index("case ARVA_PX4_START:")]
    watch = _function(loc, "void ArvaSearchLocate::watch(")
    assert "now > last_tick + ARVA_PX4_TICK_WATCHDOG_US && last_tick != _hold_for_tick" in watch
    assert "_hold_for_tick = last_tick;" in watch
    for body in (watch, _function(cpp, "void ArvaSearch::request_hold(")):
        assert "VEHICLE_CMD_SET_NAV_STATE" in body and "NAVIGATION_STATE_AUTO_LOITER" in body
    run = _function(cpp, "void ArvaSearch::Run()")
    leaving = run[run.index("if (should_exit()) {"):run.index("perf_begin(_loop_perf);")]
    assert ("if (!_supervisor.active || (_hold_requested != 0 && now - _hold_requested > ARVA_PX4_HOLD_WAIT_US)) {"
            in leaving)
    assert "request_hold(now);" in leaving and "exit_module();" in leaving
    assert "(should_exit() ? REASON_STOPPING : 0u)" in run   # a stopping module cannot be entered
    # 10 ticks, more than two of the watchdog's runs apart
    assert px4.TICK_WATCHDOG_US >= 10 * 4000 and px4.TICK_WATCHDOG_US >= 2 * 20_000


def test_arming_check_replies_carry_the_reasons_as_events(files):
    """Each reason the mode cannot run is one event in the reply, written the way PX4's events
    extractor reads external arming checks (an EVENT comment right before each call), so that
    its text reaches the vehicle's events metadata; can_arm_and_run is true only without one."""
    cpp, hpp = files["arva_search.cpp"], files["arva_search.hpp"]
    reasons = re.findall(r"static constexpr uint32_t (REASON_\w+) = 1u << (\d+);", hpp)
    assert [int(b) for _, b in reasons] == list(range(len(reasons))) and len(reasons) == 5
    reply = _function(cpp, "void ArvaSearch::reply_arming_check(")
    assert "reply.can_arm_and_run = reasons == 0u;" in reply
    calls = re.findall(r"if \(reasons & (REASON_\w+)\) \{\n\t\t/\* EVENT\n(?:\t\t \*.*\n)+\t\t \*/\n"
                       r"\t\treporter\.armingCheckFailureExt(?:<\w+>)?\(events::ID\(\"(\w+)\"\), events::Log::Error,",
                       reply)
    assert sorted(r for r, _ in calls) == sorted(r for r, _ in reasons)
    names = [n for _, n in calls]
    assert len(set(names)) == len(names) and all(n.startswith("arva_search_") for n in names)
    assert cpp.count('events::ID("') == len(names)   # every ID is one of these calls
    run = _function(cpp, "void ArvaSearch::Run()")
    for reason in (r for r, _ in reasons):
        assert reason in run
    # the commander writes its 4-byte mode bits first, then the health component index
    assert "static constexpr unsigned MODES_SIZE = 4;" in cpp
    assert "event->arguments[MODES_SIZE] = _reply.health_component_index;" in cpp


def test_dig_point_reaches_the_ground_station_in_global_coordinates(files):
    """On entering DIG and on each refinement that moves it, the dig point goes out as events
    (latitude and longitude in 1e-7 deg, altitude, radius, depth; north and east of Home) and
    as texts, from the localisation's work item: the fit's mission-frame point plus the
    controller's latest shift, placed by vehicle_local_position's reference."""
    loc, hpp = files["arva_search_locate.cpp"], files["arva_search_locate.hpp"]
    report = _function(loc, "void ArvaSearchLocate::report_dig_point()")
    assert "local[i] = _estimate.dig_ned_m[i] + (shifted ? tick.out_nav_shift_ned_m[i] : 0.f);" in report
    assert "arva_px4_local_to_global(lpos.ref_lat, lpos.ref_lon," in report and "lpos.xy_global" in report
    assert "alt = lpos.z_global ? lpos.ref_alt - local[2] : NAN;" in report
    assert "home.valid_lpos" in report and "local[0] - home.x" in report and "local[1] - home.y" in report
    sends = re.findall(r"\t\t \*/\n\t\tevents::send<([\w, ]+)>\(events::ID\(\"(\w+)\"\), events::Log::Notice,", report)
    assert sends == [("int32_t, int32_t, float, float, float", "arva_search_dig_point"),
                     ("float, float, float", "arva_search_dig_point_home")]
    assert "static_cast<int32_t>(lround(lat * 1e7)), static_cast<int32_t>(lround(lon * 1e7))" in report
    assert report.count("mavlink_log_info(") == 3
    # when: DIG entered (say) and refinements in DIG that moved the point
    run = _function(loc, "void ArvaSearchLocate::Run()")
    assert "phase == arva_dig_point_s::PHASE_DIG" in run and "< ARVA_PX4_DIG_REPORT_MOVE_M)) {" in run
    assert "report_dig_point();" in run
    say = _function(loc, "void ArvaSearchLocate::say(")
    dig = say[say.index("case arva_dig_point_s::PHASE_DIG:"):]
    assert "report_dig_point();" in dig[:dig.index("break;")]
    assert re.search(r"#define ARVA_PX4_DIG_REPORT_MOVE_M \S+ /\* 0\.05 \*/", files["arva_px4_design.h"])
    for topic in ("vehicle_local_position", "home_position", "arva_tick"):
        assert f"ORB_ID({topic})" in hpp
