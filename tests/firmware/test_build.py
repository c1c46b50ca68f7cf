"""ARM build: flags, cache, errors."""

import pytest

from tests.conftest import require_tool
from tests.firmware import tiny_program as tiny


def test_flags_are_the_toolchain_contract():
    from arva_es.codegen.toolchain import ARM_ARCH_FLAGS, FP_FLAGS
    from arva_es.firmware.build import compile_flags
    flags = compile_flags("Os", "float")
    assert all(f in flags for f in ARM_ARCH_FLAGS + FP_FLAGS)
    assert "-Os" in flags and not any(f.startswith("-DARVA_ES_REAL") for f in flags)
    assert "-DARVA_ES_REAL=double" in compile_flags("O2", "double")
    assert "-ffp-contract=off" not in compile_flags("O2", "float", fuse_multiply_add=True)
    with pytest.raises(ValueError):
        compile_flags("O3", "float")
    with pytest.raises(ValueError):
        compile_flags("O2", "half")


@pytest.mark.arm
def test_cache_is_content_addressed(tmp_path, monkeypatch):
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    from arva_es.firmware.build import build_image
    monkeypatch.setenv("ARVA_ES_CACHE", str(tmp_path))
    a = build_image(tiny.sources(), harness=None)
    stamp = a.elf.stat().st_mtime_ns
    assert build_image(tiny.sources(), harness=None).elf == a.elf
    assert a.elf.stat().st_mtime_ns == stamp                     # reused, not rebuilt
    b = build_image(tiny.sources(), harness=None, opt="Os")
    c = build_image({"tiny.c": tiny.SOURCE + "\n/* changed */\n"}, harness=None)
    assert len({a.directory, b.directory, c.directory}) == 3
    assert all(p.is_file() for p in a.library_objects + a.stack_usage + a.call_graphs)
    # nothing half-written is left behind
    assert not [p for p in (tmp_path / "firmware").iterdir() if p.name.startswith(".build-")]


@pytest.mark.arm
def test_compile_error_is_reported(tmp_path, monkeypatch):
    require_tool("arm-none-eabi-gcc", "apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi")
    from arva_es.firmware.build import FirmwareBuildError, build_image
    monkeypatch.setenv("ARVA_ES_CACHE", str(tmp_path))
    with pytest.raises(FirmwareBuildError, match="undeclared"):
        build_image({"bad.c": "int main(void) { return undeclared_name; }\n"}, harness=None)
    assert not [p for p in (tmp_path / "firmware").iterdir()]
