"""Knowledge-file validation: every problem named by file and line."""

import hashlib

import pytest

from cmr_kb.errors import CmrKbError, InputFileNotFoundError, KnowledgeFileError
from cmr_kb.kb import check_knowledge, load_knowledge, parse_knowledge
from tests.conftest import MINIMAL_KNOWLEDGE

MINIMAL = MINIMAL_KNOWLEDGE


def problems_of(tmp_path, text):
    path = tmp_path / "kb.toml"
    path.write_text(text)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    with pytest.raises(KnowledgeFileError) as info:
        load_knowledge(path)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest  # the file is untouched
    return info.value.problems, path


def test_minimal_file_loads_with_inheritance():
    kb = parse_knowledge(MINIMAL, "mini.toml")
    slots = kb.effective_slots("Loaded")
    assert slots["tip_mass"].origin == "Loaded"
    assert slots["left"].origin == "Clamped"
    assert slots["EI"].origin == "Root" and slots["EI"].value == 10.0
    assert kb.level("Root") == 0 and kb.level("Clamped") == 1 and kb.level("Loaded") == 2
    # LA = C(v) - C(v_j), Eq. (3)
    assert [kb.level_of_abstraction(n) for n in ("Root", "Clamped", "Loaded")] == [2, 1, 0]
    assert kb.candidates() == ["Clamped", "Loaded"]


def test_own_value_overrides_inherited():
    kb = parse_knowledge(MINIMAL.replace("tip_mass = 0.5", "tip_mass = 0.5\nEI = 12.0"))
    assert kb.effective_slots("Loaded")["EI"].value == 12.0
    assert kb.effective_slots("Clamped")["EI"].value == 10.0


def test_inheritance_count_equations_6_and_7():
    kb = parse_knowledge(MINIMAL)
    count = kb.inheritance_count()
    # Root: 5 own; Clamped: 1 own + 5; Loaded: 1 own + 6.
    assert count.with_inheritance == 5 + 1 + 1
    assert count.without_inheritance == 5 + 6 + 7


def test_shipped_beams_file_is_valid(beams_kb):
    assert beams_kb.root == "Beam"
    expected = {
        "ClFree",
        "ClMass",
        "ClMassLg",
        "ClSupp",
        "ClSprg",
        "PinFree",
        "SMass",
        "SMassLg",
        "Supported",
        "SprgFree",
        "SprgSupp",
        "SprgMass",
    }
    assert set(beams_kb.candidates()) == expected
    assert check_knowledge(beams_kb.path) == []


def test_toml_syntax_error_names_the_line(tmp_path):
    problems, path = problems_of(tmp_path, MINIMAL.replace("EI = 10.0", "EI = = 10.0"))
    assert len(problems) == 1
    assert str(problems[0]).startswith(f"{path}:9: TOML syntax error")


def test_unknown_parent(tmp_path):
    problems, path = problems_of(tmp_path, MINIMAL.replace('is_a = "Clamped"', 'is_a = "Clampd"'))
    assert str(problems[0]) == f"{path}:19: frame Loaded: is_a names unknown frame 'Clampd' (did you mean 'Clamped'?)"


def test_cycle(tmp_path):
    text = MINIMAL.replace('[frames.Clamped]\nis_a = "Root"', '[frames.Clamped]\nis_a = "Loaded"')
    problems, path = problems_of(tmp_path, text)
    assert any("is_a cycle" in p.message for p in problems)
    assert all(p.line in (15, 19) for p in problems if "cycle" in p.message)


def test_negative_ei(tmp_path):
    problems, path = problems_of(tmp_path, MINIMAL.replace("EI = 10.0", "EI = -10.0"))
    assert str(problems[0]) == f"{path}:9: frame Root: slot 'EI': must be greater than 0, not -10.0"


def test_misspelled_slot_is_an_error(tmp_path):
    problems, path = problems_of(tmp_path, MINIMAL.replace("tip_mass = 0.5", "tipmass = 0.5"))
    assert str(problems[0]) == f"{path}:20: frame Loaded: unknown slot 'tipmass' (did you mean 'tip_mass'?)"


def test_end_condition_vocabulary(tmp_path):
    problems, _ = problems_of(tmp_path, MINIMAL.replace('left = "clamped"', 'left = "welded"'))
    assert problems[0].line == 16 and "welded" in problems[0].message and "clamped" in problems[0].message


def test_damping_outside_unit_interval(tmp_path):
    problems, _ = problems_of(tmp_path, MINIMAL.replace("elements = 8", "elements = 8\ndamping_ratio = 1.0"))
    assert problems[0].line == 12 and "damping_ratio" in problems[0].message


def test_sensor_outside_the_beam_reported_where_it_arises(tmp_path):
    problems, path = problems_of(tmp_path, MINIMAL.replace('left = "clamped"', 'left = "clamped"\nlength = 1.5'))
    assert len(problems) == 1  # Loaded inherits the same problem but does not repeat it
    assert problems[0].line == 17 and "x = 2 m is outside the beam [0, 1.5] m" in problems[0].message


def test_duplicate_frame(tmp_path):
    problems, path = problems_of(tmp_path, MINIMAL + '\n[frames.Clamped]\nis_a = "Root"\n')
    assert str(problems[0]) == f"{path}:22: duplicate frame 'Clamped' (first declared at line 14)"


def test_second_root(tmp_path):
    problems, _ = problems_of(tmp_path, MINIMAL + "\n[frames.Orphan]\nlength = 1.0\n")
    assert problems[0].line == 22 and "second root" in problems[0].message


def test_child_must_add_a_deeper_characteristic(tmp_path):
    problems, _ = problems_of(tmp_path, MINIMAL + '\n[frames.Same]\nis_a = "Loaded"\nEI = 3.0\n')
    assert problems[0].line == 22 and "sets no distinguishing characteristic" in problems[0].message


def test_missing_required_slot(tmp_path):
    problems, _ = problems_of(tmp_path, MINIMAL.replace("rhoA = 1.0\n", ""))
    assert any("'rhoA' is set neither" in p.message for p in problems)


def test_spring_end_needs_a_spring(tmp_path):
    problems, _ = problems_of(tmp_path, MINIMAL.replace('left = "clamped"', 'left = "spring"'))
    assert problems[0].line == 16 and "left_k or left_kr" in problems[0].message


def test_header_problems(tmp_path):
    problems, _ = problems_of(tmp_path, MINIMAL.replace('"tip_mass"]', '"tipmass"]'))
    assert problems[0].line == 3 and "'tipmass' is not a slot" in problems[0].message
    problems, _ = problems_of(tmp_path, MINIMAL.replace("[knowledge]", "[knowledg]"))
    assert any("missing [knowledge] table" in p.message for p in problems)
    assert any("unknown top-level table [knowledg]" in p.message for p in problems)


def test_several_problems_are_all_reported(tmp_path):
    text = MINIMAL.replace("EI = 10.0", "EI = -1.0").replace("tip_mass = 0.5", "tip_mas = 0.5")
    problems, _ = problems_of(tmp_path, text)
    assert [p.line for p in problems] == [9, 20]


def test_errors_derive_from_project_root_and_builtins(tmp_path):
    with pytest.raises(InputFileNotFoundError) as info:
        load_knowledge(tmp_path / "nope.toml")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, CmrKbError)
    assert str(info.value) == f"{tmp_path / 'nope.toml'}: knowledge file not found"
    with pytest.raises(ValueError):
        parse_knowledge("x = ")


def test_grouped_characteristic_counts_once():
    text = MINIMAL.replace(
        'characteristics = ["left", "tip_mass"]', 'characteristics = [["left", "right"], "tip_mass"]'
    )
    text += '\n[frames.Supp]\nis_a = "Root"\nleft = "clamped"\nright = "pinned"\n'
    kb = parse_knowledge(text)
    assert kb.level("Supp") == 1 and kb.level_of_abstraction("Supp") == 1
    assert kb.characteristics == ["left+right", "tip_mass"]
