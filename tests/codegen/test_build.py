"""The generated C compiles warning-free on the host and the Cortex-M4F, uses no double, no
libm and nothing outside the freestanding C library, and cppcheck finds nothing."""

from __future__ import annotations

import subprocess

import pytest

from arva_es.codegen import toolchain
from tests.conftest import require_tool

from .helpers import GENERATED

LIBRARY_SOURCES = ("arva_es_math.c", "arva_es.c")
#: Our own cross-file references: defined in the other object of the library.
OWN = {"arva_es_sinf", "arva_es_cosf", "arva_es_cbrtf", "arva_es_wrap_pi"}   # arva_es_math.c


def _compile(source, **kw):
    try:
        return toolchain.compile_object(GENERATED / source, **kw)
    except subprocess.CalledProcessError as exc:
        pytest.fail(f"{source} does not compile cleanly ({' '.join(exc.cmd)}):\n{exc.stderr}")


@pytest.mark.parametrize("source", LIBRARY_SOURCES)
@pytest.mark.parametrize("opt", ["-O2", "-Os"])
def test_host_build_clean_and_self_contained(source, opt):
    require_tool(toolchain.HOST_CC)
    obj = _compile(source, target="host", opt=opt)
    undefined = set(toolchain.undefined_symbols(obj)) - OWN
    assert undefined <= toolchain.ALLOWED_UNDEFINED, f"calls outside the library: {undefined}"


@pytest.mark.arm
@pytest.mark.parametrize("source", LIBRARY_SOURCES)
@pytest.mark.parametrize("opt", toolchain.ARM_OPT_LEVELS)
def test_arm_build_clean_no_double_no_libm(source, opt):
    require_tool(toolchain.ARM_CC, "apt-get install gcc-arm-none-eabi")
    require_tool(toolchain.ARM_NM)
    obj = _compile(source, target="arm", opt=opt)
    undefined = set(toolchain.undefined_symbols(obj, nm=toolchain.ARM_NM)) - OWN
    assert not [s for s in undefined if s.startswith("__aeabi_d")], f"double arithmetic: {undefined}"
    assert undefined <= toolchain.ALLOWED_UNDEFINED, f"calls outside the library: {undefined}"
    # no double-precision VFP instruction either (the FPU is single precision only)
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(obj)], check=True,
                         capture_output=True, text=True).stdout
    assert ".f64" not in dis


def test_checker_catches_double():
    """The symbol check can fail: the double build needs software double helpers."""
    require_tool(toolchain.ARM_CC)
    obj = _compile("arva_es.c", target="arm", opt="-O2", defines=["ARVA_ES_REAL=double"],
                   warnings=False)
    undefined = set(toolchain.undefined_symbols(obj, nm=toolchain.ARM_NM))
    assert any(s.startswith("__aeabi_d") for s in undefined)


@pytest.mark.arm
@pytest.mark.parametrize("source", LIBRARY_SOURCES)
def test_double_build_compiles_warning_free(source):
    require_tool(toolchain.HOST_CC)
    _compile(source, target="host", defines=["ARVA_ES_REAL=double"])


def test_cppcheck_clean(tmp_path):
    exe = require_tool("cppcheck")
    res = subprocess.run([exe, "--enable=warning,style,performance,portability",
                          "--error-exitcode=1", "--std=c99", "--inline-suppr", "--quiet",
                          f"--cppcheck-build-dir={tmp_path}", f"-I{GENERATED}", str(GENERATED)],
                         capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr


def test_no_forbidden_constructs():
    """No heap, no globals with state, no libm header, no double literal in the library."""
    import re
    for name in ("arva_es.c", "arva_es_math.c", "arva_es.h", "arva_es_math.h", "arva_es_config.h"):
        text = (GENERATED / name).read_text()
        code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
        assert "malloc" not in code and "<math.h>" not in code
        # the only mentions: the switch of the cost-comparison build and its sqrt
        rest = re.sub(r"ARVA_ES_REAL_IS_DOUBLE\w*", "", code).replace("__builtin_sqrt(x)", "")
        assert "double" not in rest, name
        # file-scope objects are const tables only
        for m in re.finditer(r"(?m)^(static\s+)?(?!const)(\w+)\s+\w+(\[[^\]]*\])*\s*(=|;)", code):
            assert m.group(2) in ("typedef", "return"), f"{name}: file-scope variable {m.group(0)!r}"
        # every real literal carries the f suffix (a bare 0.5 would be a double)
        assert not re.search(r"(?<![\w.])\d+\.\d*(e[+-]?\d+)?(?![\w.])", code), name
