"""Output folders: validated before any work, replaced atomically, links kept, no leftovers."""

from __future__ import annotations

import os

import pytest

from arva_es import cli, files
from arva_es.errors import OutputPathError

FILES = {"a.h": "A\n", "sub/b.c": "B\n"}


def _tree(root):
    return {str(p.relative_to(root)): (os.readlink(p) if p.is_symlink() else
                                       p.read_text() if p.is_file() else "<dir>")
            for p in sorted(root.rglob("*"))}


def test_new_folder_and_replacement_keep_foreign_entries_and_links(tmp_path):
    out = tmp_path / "out"
    files.replace_folder(out, FILES)
    (out / "notes.txt").write_text("mine")
    (out / "data").mkdir()
    (out / "data" / "x").write_text("x")
    os.symlink("notes.txt", out / "link-to-notes")
    os.symlink("/nonexistent/anywhere", out / "dangling")
    files.replace_folder(out, {"a.h": "A2\n", "sub/b.c": "B2\n"})
    assert (out / "link-to-notes").is_symlink() and os.readlink(out / "link-to-notes") == "notes.txt"
    assert (out / "dangling").is_symlink()
    assert _tree(out) == {"a.h": "A2\n", "data": "<dir>", "data/x": "x", "dangling": "/nonexistent/anywhere",
                          "link-to-notes": "notes.txt", "notes.txt": "mine", "sub": "<dir>",
                          "sub/b.c": "B2\n"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]      # no .tmp-/.old- left


def test_link_to_a_folder_is_followed_and_kept(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (real / "old.txt").write_text("old")
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    written = files.replace_folder(link, FILES)
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert (real / "a.h").read_text() == "A\n" and (real / "old.txt").read_text() == "old"
    assert written[0] == link / "a.h"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link", "real"]


def test_failed_swap_restores_the_old_folder_without_leftovers(tmp_path, monkeypatch):
    out = tmp_path / "out"
    files.replace_folder(out, FILES)
    before = _tree(out)
    real_replace = os.replace
    calls = []

    def failing(src, dst):
        calls.append((src, dst))
        if len(calls) == 2:                  # the staging -> target rename
            raise OSError("simulated failure")
        return real_replace(src, dst)

    monkeypatch.setattr(files.os, "replace", failing)
    with pytest.raises(OSError, match="simulated"):
        files.replace_folder(out, {"a.h": "new\n"})
    monkeypatch.undo()
    assert _tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    out = tmp_path / "out"

    class Boom(dict):
        def items(self):
            yield "a.h", "A\n"
            raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        files.replace_folder(out, Boom())
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_text("x") and p, "exists and is not a folder"),
    (lambda p: p.symlink_to(p.parent / "missing") or p, "which does not exist"),
    (lambda p: (p.mkdir(), os.chmod(p, 0o555)) and p, "is read-only"),
    (lambda p: (p.mkdir(), os.chmod(p, 0o555)) and p / "child", "read-only"),
])
def test_unusable_output_folders_are_named(tmp_path, make, message):
    target = make(tmp_path / "out")
    try:
        with pytest.raises(OutputPathError, match=message):
            files.check_output_dir(target)
    finally:
        if (tmp_path / "out").is_dir():
            os.chmod(tmp_path / "out", 0o755)


def test_working_folder_and_its_parents_are_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for out in (".", str(tmp_path), str(tmp_path.parent), "/"):
        with pytest.raises(OutputPathError, match="working folder"):
            files.check_output_dir(out)


@pytest.mark.parametrize("command", ["generate", "px4", "sim", "run"])
def test_every_command_refuses_a_file_as_out_before_any_work(command, tmp_path, capsys):
    target = tmp_path / "a-file"
    target.write_text("keep me")
    assert cli.main([command, "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert "OutputPathError" in err and "is not a folder" in err
    assert target.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_read_only_out_and_dot_exit_2(tmp_path, monkeypatch, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    try:
        assert cli.main(["generate", "--out", str(ro)]) == 2
        assert "read-only" in capsys.readouterr().err
        assert list(ro.iterdir()) == []
    finally:
        os.chmod(ro, 0o755)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["generate", "--out", "."]) == 2
    assert "working folder" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ro"]


@pytest.mark.parametrize("argv, message", [
    (["sim", "--duration", "inf"], "--duration"),
    (["sim", "--duration", "nan"], "--duration"),
    (["sim", "--duration", "0"], "--duration"),
    (["sim", "--duration", "1e12"], "--duration"),
    (["run", "--duration", "-3"], "--duration"),
    (["compare", "--duration", "inf", "--modes", "mil,sil"], "--duration"),
    (["sim", "--seed", "-1"], "--seed"),
])
def test_bad_durations_and_seeds_exit_2_before_any_work(argv, message, tmp_path, capsys):
    out = tmp_path / "o"
    extra = ["--out", str(out)] if argv[0] in ("sim", "run") else []
    assert cli.main(argv + extra) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077])
def test_written_files_get_the_mode_of_a_plain_write(tmp_path, umask):
    """0o666 minus the umask for a new file (mkstemp alone gives 0o600), the old file's
    mode for a replaced one; folder members as a plain write gives them too."""
    old = os.umask(umask)
    try:
        new = files.write_text_atomic(tmp_path / "new.json", "{}\n")
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
        kept = tmp_path / "kept.txt"
        kept.write_text("old")
        os.chmod(kept, 0o640)
        files.write_text_atomic(kept, "new")
        written = files.replace_folder(tmp_path / "out", FILES)
    finally:
        os.umask(old)
    assert (new.stat().st_mode & 0o777) == (plain.stat().st_mode & 0o777) == 0o666 & ~umask
    assert (kept.stat().st_mode & 0o777) == 0o640 and kept.read_text() == "new"
    assert all((p.stat().st_mode & 0o777) == 0o666 & ~umask for p in written)
    assert files._umask() == old
