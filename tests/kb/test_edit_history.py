"""The editor's undo history, edits checked one by one, read-only files and saving to a new file."""

import tomllib

import pytest

from cmr_kb.errors import KnowledgeFileError
from cmr_kb.kb import load_knowledge
from cmr_kb.kb.edit import KnowledgeEditor, format_slot_value, is_shipped_knowledge, parse_slot_assignment
from tests.conftest import BEAMS


@pytest.fixture
def copy(tmp_path):
    path = tmp_path / "space.toml"
    path.write_text(BEAMS.read_text())
    return path


def test_undo_and_redo_walk_the_history_back_to_the_exact_text(copy):
    original = copy.read_text()
    editor = KnowledgeEditor(copy, check_each=True)
    editor.set("ClSprg", {"right_k": 500.0})
    after_set = editor.text()
    editor.add("ClMassXL", "ClFree", slots={"tip_mass": 0.25})
    editor.rename("ClFree", "Cantilever")
    assert editor.history == ["set ClSprg: right_k", "add ClMassXL under ClFree", "rename ClFree to Cantilever"]
    assert editor.undo() == "rename ClFree to Cantilever"
    assert "ClFree" in editor.frame_names() and "Cantilever" not in editor.frame_names()
    assert editor.undo() == "add ClMassXL under ClFree"
    assert editor.text() == after_set
    assert editor.undo() == "set ClSprg: right_k"
    assert editor.text() == original and not editor.modified and editor.undo() is None
    assert editor.redo() == "set ClSprg: right_k"
    assert tomllib.loads(editor.text())["frames"]["ClSprg"]["right_k"] == 500.0
    # a new edit forgets what was undone
    editor.set("ClMass", {"tip_mass": 0.06})
    assert not editor.can_redo and editor.redo() is None
    editor.save()
    kb = load_knowledge(copy)
    assert kb.slot_values("ClSprg")["right_k"] == 500.0 and kb.slot_values("ClMass")["tip_mass"] == 0.06
    assert "ClMassXL" not in kb.frames
    assert [c["key"] for c in editor.save().changes] == ["right_k", "tip_mass"]


def test_a_refused_edit_is_rolled_back_whole_and_is_no_step(copy):
    editor = KnowledgeEditor(copy, check_each=True)
    before = editor.text()
    # EI = 8.0 alone would be valid: the whole edit goes, not only its bad half.
    with pytest.raises(KnowledgeFileError, match="slot 'rhoA': must be greater than 0"):
        editor.set("ClFree", {"EI": 8.0, "rhoA": -1.0})
    with pytest.raises(KnowledgeFileError, match="sets no distinguishing characteristic"):
        editor.add("Twin", "ClFree")
    with pytest.raises(KnowledgeFileError, match="'is_a' is not a slot"):
        editor.set("ClFree", {"EI": 8.0, "is_a": "Beam"})
    assert editor.text() == before and editor.history == [] and editor.changes == []
    # without check_each (the CLI) an edit may pass through an invalid state; save checks
    loose = KnowledgeEditor(copy)
    loose.set("ClFree", {"sensors_x": [0.5, 1.5]})
    loose.set("Beam", {"length": 1.5})
    assert loose.knowledge().slot_values("ClFree")["sensors_x"] == [0.5, 1.5]


def test_a_read_only_editor_refuses_to_save_and_saves_to_a_new_file(copy, tmp_path):
    editor = KnowledgeEditor(copy, read_only=True, check_each=True)
    editor.set("ClSprg", {"right_k": 500.0})
    with pytest.raises(KnowledgeFileError, match="kb new --from default PATH"):
        editor.save()
    assert copy.read_text() == BEAMS.read_text()
    with pytest.raises(KnowledgeFileError, match="exists already"):
        editor.save_as(copy)
    target = tmp_path / "mine.toml"
    editor.save_as(target)
    assert editor.path == target and not editor.read_only and not editor.modified
    text = target.read_text()
    assert "right_k = 500.0           # N/m" in text and "# Model space R for a flexible" in text
    editor.set("ClSprg", {"right_k": 600.0})
    editor.save()
    assert load_knowledge(target).slot_values("ClSprg")["right_k"] == 600.0
    assert (tmp_path / "mine.toml.bak").read_text() == text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml", "mine.toml.bak", "space.toml"]


def test_the_shipped_files_are_recognised():
    assert is_shipped_knowledge(BEAMS)


def test_own_values_are_the_frame_table_as_written(copy):
    editor = KnowledgeEditor(copy)
    assert editor.own_values("ClSprg") == {"left": "clamped", "right": "spring", "right_k": 400.0}
    assert editor.own_values("ClMass") == {"tip_mass": 0.04}


@pytest.mark.parametrize(
    "value,text",
    [
        (8.3, "8.3"),
        (20, "20"),
        (1e-05, "1e-05"),
        ("clamped", "clamped"),
        ("true", '"true"'),
        ("two words", '"two words"'),
        (True, "true"),
        ([0.5, 1.0], "[0.5, 1.0]"),
        ([{"x": 0.5, "m": 0.1}], "[{ x = 0.5, m = 0.1 }]"),
        (["a b", "c"], '["a b", "c"]'),
    ],
)
def test_slot_values_are_written_as_parse_slot_assignment_reads_them(value, text):
    assert format_slot_value(value) == text
    assert parse_slot_assignment(f"slot={text}") == ("slot", value)
