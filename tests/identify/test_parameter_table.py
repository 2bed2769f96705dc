"""The [parameters] table of a knowledge file: inheritance and file:line validation."""

import pytest

from cmr_kb.errors import KnowledgeFileError
from cmr_kb.kb import load_knowledge
from tests.conftest import MINIMAL_KNOWLEDGE

BASE = MINIMAL_KNOWLEDGE


def load(tmp_path, text):
    path = tmp_path / "kb.toml"
    path.write_text(text)
    return load_knowledge(path)


def problems(tmp_path, text):
    with pytest.raises(KnowledgeFileError) as info:
        load(tmp_path, text)
    return [str(p) for p in info.value.problems]


def test_no_table_means_the_stiffness_scale_alone(tmp_path):
    kb = load(tmp_path, BASE)
    declared = kb.declared_parameters("Loaded")
    assert list(declared) == ["EI"]
    assert declared["EI"][0].scale == [0.25, 4.0]


def test_frames_add_narrow_and_remove(tmp_path):
    text = (
        BASE
        + """
[frames.Loaded.parameters]
tip_mass = { bounds = [0.0, 2.0] }
EI = { scale = [0.9, 1.1] }
rhoA = { free = false }

[parameters]
EI = { scale = [0.5, 2.0] }
rhoA = { scale = [0.5, 2.0] }
"""
    )
    kb = load(tmp_path, text)
    assert set(kb.declared_parameters("Clamped")) == {"EI", "rhoA"}
    loaded = kb.declared_parameters("Loaded")
    assert set(loaded) == {"EI", "tip_mass"}
    assert loaded["EI"][0].scale == [0.9, 1.1] and loaded["EI"][1] == "Loaded"
    assert loaded["tip_mass"][0].bounds == [0.0, 2.0]


def test_bad_entries_name_file_and_line(tmp_path):
    text = (
        BASE
        + """
[parameters]
tipmass = { scale = [0.5, 2.0] }
rhoA = { scale = [2.0, 0.5] }
tip_mass = { scale = [0.5, 2.0], bounds = [0.0, 1.0] }
damping_ratio = { bounds = [0.0, 1.5] }
EI = { scale = [0.8, 0.9] }
"""
    )
    found = problems(tmp_path, text)
    path = str(tmp_path / "kb.toml")
    assert any(
        p.startswith(f"{path}:23:") and "'tipmass' cannot be identified (did you mean 'tip_mass'?)" in p for p in found
    )
    assert any(p.startswith(f"{path}:24:") and "must be below the upper bound" in p for p in found)
    assert any(p.startswith(f"{path}:25:") and "exactly one of scale" in p for p in found)
    assert any(p.startswith(f"{path}:26:") and "[0, 1)" in p for p in found)
    assert any(p.startswith(f"{path}:27:") and "must contain 1" in p for p in found)


# Alike in shape to the test above: another table and other findings (the model, not the entry).
def test_parameters_that_do_not_enter_the_model_are_refused(tmp_path):
    text = (
        BASE
        + """
[frames.Clamped.parameters]
tip_mass = { scale = [0.5, 2.0] }
right_k = { bounds = [0.0, 100.0] }
"""
    )
    found = problems(tmp_path, text)
    path = str(tmp_path / "kb.toml")
    # Clamped has no tip mass: a scale of 0 is 0.
    assert any(p.startswith(f"{path}:23:") and "a priori value in frame Clamped is 0" in p for p in found)
    assert any(p.startswith(f"{path}:24:") and "right end is 'free'" in p for p in found)


def test_the_shipped_file_declares_a_set_per_family():
    from cmr_kb.kb import default_knowledge_path

    kb = load_knowledge(default_knowledge_path())
    assert {"EI", "rhoA", "damping_ratio"} <= set(kb.declared_parameters("ClFree"))
    assert "tip_mass" in kb.declared_parameters("ClMass")
    assert {"left_k", "left_kr", "tip_mass"} <= set(kb.declared_parameters("SprgMass"))
    assert "right_k" in kb.declared_parameters("ClSprg")
