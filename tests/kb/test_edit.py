"""Editing knowledge files: comments kept, whole-file validation, atomic writes, concurrent edits."""

import subprocess
import sys
import tomllib

import pytest

from cmr_kb.errors import KnowledgeFileError
from cmr_kb.kb import load_knowledge
from cmr_kb.kb.edit import KnowledgeEditor, create_knowledge_file, edit_knowledge, parse_slot_assignment
from tests.conftest import BEAMS, ROOT


@pytest.fixture
def copy(tmp_path):
    path = tmp_path / "space.toml"
    path.write_text(BEAMS.read_text())
    return path


def changed_lines(before: str, after: str) -> list[tuple[str, str]]:
    a, b = before.splitlines(), after.splitlines()
    assert len(a) == len(b)
    return [(x, y) for x, y in zip(a, b) if x != y]


def test_set_changes_one_line_and_keeps_its_comment(copy):
    before = copy.read_text()
    edit_knowledge(copy, lambda e: e.set("ClSprg", {"right_k": 500.0}))
    after = copy.read_text()
    assert changed_lines(before, after) == [("right_k = 400.0           # N/m", "right_k = 500.0           # N/m")]
    assert tomllib.loads(after)["frames"]["ClSprg"]["right_k"] == 500.0
    assert (copy.parent / "space.toml.bak").read_text() == before


def test_add_rename_and_move_give_the_net_the_file_describes(copy):
    def edits(e):
        e.add("ClMassXL", "ClFree", "a very heavy payload", {"tip_mass": 0.25})
        e.rename("ClFree", "Cantilever")
        e.move("SprgMass", "Cantilever")

    result = edit_knowledge(copy, edits)
    data = tomllib.loads(copy.read_text())["frames"]
    assert "ClFree" not in data and data["Cantilever"]["left"] == "clamped"
    assert {n for n, t in data.items() if t.get("is_a") == "Cantilever"} == {
        "ClMass",
        "ClMassLg",
        "ClMassXL",
        "SprgMass",
    }
    kb = load_knowledge(copy)
    assert kb.slot_values("ClMassXL")["tip_mass"] == 0.25 and kb.slot_values("ClMassXL")["left"] == "clamped"
    assert result.action == "add+rename+mv"
    # Every comment of the original file is still there.
    comments = [line.split("#", 1)[1] for line in BEAMS.read_text().splitlines() if "#" in line]
    text = copy.read_text()
    assert all(c in text for c in comments)


def test_an_invalid_edit_leaves_the_file_byte_identical(copy):
    before = copy.read_bytes()
    with pytest.raises(KnowledgeFileError, match="slot 'EI': must be greater than 0"):
        edit_knowledge(copy, lambda e: e.set("ClSprg", {"EI": -1.0}))
    with pytest.raises(KnowledgeFileError, match="has children"):
        edit_knowledge(copy, lambda e: e.remove("ClFree"))
    with pytest.raises(KnowledgeFileError, match="unknown frame 'ClFre'"):
        edit_knowledge(copy, lambda e: e.move("ClMass", "ClFre"))
    assert copy.read_bytes() == before
    assert sorted(p.name for p in copy.parent.iterdir()) == ["space.toml"]


def test_remove_with_reparent_moves_the_children_to_the_grandparent(copy):
    edit_knowledge(copy, lambda e: e.remove("SprgFree", reparent=True))
    data = tomllib.loads(copy.read_text())["frames"]
    assert "SprgFree" not in data and data["SprgMass"]["is_a"] == "Beam"


def test_a_concurrent_edit_is_refused_rather_than_lost(copy):
    first, second = KnowledgeEditor(copy), KnowledgeEditor(copy)
    first.set("ClMass", {"tip_mass": 0.05})
    second.set("ClMassLg", {"tip_mass": 0.2})
    first.save()
    with pytest.raises(KnowledgeFileError, match="changed on disk"):
        second.save()
    data = tomllib.loads(copy.read_text())["frames"]
    assert data["ClMass"]["tip_mass"] == 0.05 and data["ClMassLg"]["tip_mass"] == 0.10


def test_a_file_inside_the_installed_package_is_never_edited(copy, monkeypatch):
    import cmr_kb.kb.edit as edit

    monkeypatch.setattr(edit, "_PACKAGE_DIR", copy.parent)
    with pytest.raises(KnowledgeFileError, match="kb new --from default"):
        KnowledgeEditor(copy)


def test_new_files_are_valid_and_never_overwrite(tmp_path):
    minimal = tmp_path / "min.toml"
    create_knowledge_file(minimal)
    assert len(load_knowledge(minimal).candidates()) == 1
    assert "#" in minimal.read_text()
    copied = tmp_path / "copy.toml"
    create_knowledge_file(copied, "default")
    assert copied.read_text() == BEAMS.read_text()
    with pytest.raises(KnowledgeFileError, match="exists already"):
        create_knowledge_file(copied)


@pytest.mark.parametrize(
    "text,expected",
    [
        ("EI=8.3", ("EI", 8.3)),
        ("left=clamped", ("left", "clamped")),
        ("sensors_x=[0.5, 1.0]", ("sensors_x", [0.5, 1.0])),
        ('doc="two words"', ("doc", "two words")),
    ],
)
def test_slot_assignments_are_toml_values(text, expected):
    assert parse_slot_assignment(text) == expected


def test_the_edit_commands_report_located_errors_and_exit_2(copy):
    before = copy.read_bytes()
    run = lambda *a: subprocess.run(
        [sys.executable, "-m", "cmr_kb", "kb", *a, "--kb", str(copy)], capture_output=True, text=True, cwd=ROOT
    )
    out = run("set", "ClSprg", "EI=-1")
    assert out.returncode == 2 and "Traceback" not in out.stderr
    file_part, line, message = out.stderr.splitlines()[0].split(":", 2)
    assert file_part == str(copy) and line.isdigit() and "must be greater than 0" in message
    assert copy.read_bytes() == before
    out = run("add", "ClMassXL", "--is-a", "ClFree", "--set", "tip_mass=0.3", "--json")
    assert out.returncode == 0, out.stderr
    assert load_knowledge(copy).slot_values("ClMassXL")["tip_mass"] == 0.3


def test_rename_carries_the_frames_parameter_table_and_the_rules_that_name_it(copy):
    copy.write_text(
        copy.read_text() + '\n[[rules]]\nname = "spring_probe"\nsalience = 5\nbecause = "b"\n'
        "when = [\"Controller.model in ['SprgFree', 'ClSupp']\", \"Tracker.bad > 2\"]\n"
        'action = "request_probe"\n'
    )
    before = copy.read_text()
    edit_knowledge(copy, lambda e: e.rename("SprgFree", "SpringFree"))
    after = copy.read_text()
    # Exactly the lines a textual rename changes: the header, its [parameters] subtable, the
    # child's is_a and the rule's condition; comments and layout stay.
    assert changed_lines(before, after) == [
        (x, x.replace("SprgFree", "SpringFree")) for x in before.splitlines() if "SprgFree" in x
    ]
    kb = load_knowledge(copy)
    assert "left_k" in kb.declared_parameters("SpringFree")
    assert kb.rules[-1].conditions[0].text == "Controller.model in ['SpringFree', 'ClSupp']"


def test_the_shipped_rules_survive_an_edit(copy):
    edit_knowledge(copy, lambda e: e.set("ClSprg", {"right_k": 500.0}))
    assert [r.name for r in load_knowledge(copy).rules] == ["tip_support_chatter"]
