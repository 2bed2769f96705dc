"""Knowledge-file edits never write what is not the user's knowledge file: symbolic links at the
backup and temporary names, a full disk, a kill between the steps, an edit through a link."""

import errno
import os
import signal
import subprocess
import sys
import tomllib

import pytest

from cmr_kb.cli import main
from cmr_kb.errors import KnowledgeFileError
from cmr_kb.kb import parse_knowledge
from cmr_kb.kb.edit import KnowledgeEditor, edit_knowledge, parse_slot_assignment
from tests.conftest import BEAMS, ROOT


@pytest.fixture
def kb(tmp_path):
    path = tmp_path / "kb.toml"
    path.write_text(BEAMS.read_text())
    return path


def _right_k(path):
    return tomllib.loads(path.read_text())["frames"]["ClSprg"]["right_k"]


def test_a_symlink_at_the_backup_name_is_replaced_not_followed(kb, capsys):
    notes = kb.parent / "notes.txt"
    notes.write_text("my notes\n")
    (kb.parent / "kb.toml.bak").symlink_to("notes.txt")
    before = kb.read_text()
    assert main(["kb", "set", "ClSprg", "right_k=401", "--kb", str(kb)]) == 0
    assert notes.read_text() == "my notes\n"
    backup = kb.parent / "kb.toml.bak"
    assert not backup.is_symlink() and backup.read_text() == before
    assert _right_k(kb) == 401


def test_a_symlink_planted_at_a_temporary_name_is_never_followed(kb):
    victim = kb.parent / "victim.txt"
    victim.write_text("precious\n")
    # The names the temporaries once had (NAME.PID.tmp) and a range of random-looking ones.
    for name in [f".kb.toml.{os.getpid()}.tmp", f".kb.toml.bak.{os.getpid()}.tmp"]:
        (kb.parent / name).symlink_to("victim.txt")
    edit_knowledge(kb, lambda e: e.set("ClSprg", {"right_k": 402.0}))
    assert victim.read_text() == "precious\n"
    assert not kb.is_symlink() and _right_k(kb) == 402


def test_an_edit_through_a_symlinked_knowledge_file_edits_the_real_file_and_says_so(tmp_path, capsys):
    real_dir = tmp_path / "real"
    real_dir.mkdir()
    real = real_dir / "beams.toml"
    real.write_text(BEAMS.read_text())
    link = tmp_path / "kb.toml"
    link.symlink_to(real)
    assert main(["kb", "set", "ClSprg", "right_k=403", "--kb", str(link)]) == 0
    assert link.is_symlink() and _right_k(real) == 403
    assert (real_dir / "beams.toml.bak").exists()
    out = capsys.readouterr().out
    assert "symbolic link" in out and str(real) in out


class _FullDisk:
    """``os.fdopen`` whose handles take ``room`` bytes, then fail as a full disk does."""

    def __init__(self, room: int):
        self.room = room
        self.real = os.fdopen

    def __call__(self, fd, *args, **kwargs):
        handle = self.real(fd, *args, **kwargs)
        room = self.room

        class Handle:
            def __enter__(self):
                return self

            def __exit__(self, *exc):
                handle.close()

            def write(self, data):
                handle.write(data[:room])
                handle.flush()
                raise OSError(errno.ENOSPC, "No space left on device")

        return Handle()


def test_a_full_disk_refuses_the_edit_and_keeps_file_and_backup_whole(kb, monkeypatch):
    edit_knowledge(kb, lambda e: e.set("ClSprg", {"right_k": 401.0}))
    backup = kb.parent / "kb.toml.bak"
    file_before, backup_before = kb.read_bytes(), backup.read_bytes()
    monkeypatch.setattr(os, "fdopen", _FullDisk(4096))
    with pytest.raises(KnowledgeFileError, match="no space left"):
        edit_knowledge(kb, lambda e: e.set("ClSprg", {"right_k": 402.0}))
    monkeypatch.undo()
    assert kb.read_bytes() == file_before and backup.read_bytes() == backup_before
    parse_knowledge(backup.read_text(), backup)
    assert sorted(p.name for p in kb.parent.iterdir()) == ["kb.toml", "kb.toml.bak"]


_KILL_AT = """
import os, signal, sys
from cmr_kb.kb.edit import edit_knowledge
step, calls = int(sys.argv[2]), [0]
def killing(real):
    def call(*args):
        if calls[0] == step:
            os.kill(os.getpid(), signal.SIGKILL)
        calls[0] += 1
        return real(*args)
    return call
os.replace, os.fsync = killing(os.replace), killing(os.fsync)
edit_knowledge(sys.argv[1], lambda e: e.set("ClSprg", {"right_k": 404.0}))
"""


# The steps of a save: sync the backup's temporary, rename it, sync the folder, then the
# same for the file; a SIGKILL before each, and after the last.
@pytest.mark.parametrize("step", range(7))
def test_a_sigkill_at_any_step_leaves_a_valid_file_and_backup(kb, step):
    before = kb.read_text()
    run = subprocess.run([sys.executable, "-c", _KILL_AT, str(kb), str(step)], cwd=ROOT)
    assert run.returncode == (-signal.SIGKILL if step < 6 else 0)
    parse_knowledge(kb.read_text(), kb)
    assert _right_k(kb) == (400.0 if step < 5 else 404.0)
    backup = kb.parent / "kb.toml.bak"
    if backup.exists():
        assert backup.read_text() == before
    # The killed run's temporaries are removed by the next edit, which succeeds.
    edit_knowledge(kb, lambda e: e.set("ClSprg", {"right_k": 406.0}))
    assert sorted(p.name for p in kb.parent.iterdir()) == ["kb.toml", "kb.toml.bak"]


def test_save_as_never_writes_through_a_symlink_at_the_new_name(kb, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    target = tmp_path / "new.toml"
    target.symlink_to(victim)
    editor = KnowledgeEditor(kb)
    editor.set("ClSprg", {"right_k": 405.0})
    with pytest.raises(KnowledgeFileError, match="exists already"):
        editor.save_as(target)
    assert victim.read_text() == "precious\n"


@pytest.mark.parametrize("text", ["right_k=403\nEI = 99", "right_k=403\r\nEI = 99"])
def test_a_value_with_a_second_line_is_refused_not_cut(text, kb, capsys):
    with pytest.raises(KnowledgeFileError, match="one line"):
        parse_slot_assignment(text)
    before = kb.read_bytes()
    assert main(["kb", "set", "ClSprg", text, "--kb", str(kb)]) == 2
    assert kb.read_bytes() == before
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "one line" in err
