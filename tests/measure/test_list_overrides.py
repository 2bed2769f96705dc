"""List-valued slots at the plant's doors: ``simulate --set``, the Measure tab's field and
plant files take ``supports = [0.6]`` as scenarios and knowledge files do, and refuse a
bad list with one located line."""

import pytest

from cmr_kb.cli import main
from cmr_kb.errors import ModelError
from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.measure import load_plant, make_plant, read_measurement
from cmr_kb.measure.plant import parse_overrides, split_overrides
from cmr_kb.structures import modal_response

KB = load_knowledge(default_knowledge_path())


def test_a_list_value_is_read_as_toml_writes_it():
    assert parse_overrides(["supports=[0.6]", "EI=8.27"]) == {"supports": [0.6], "EI": 8.27}
    assert parse_overrides(["sensors_x = [0.5, 1]"]) == {"sensors_x": [0.5, 1.0]}
    assert split_overrides("EI=8.27  supports=[0.6, 0.8] tip_mass=0.05") == [
        "EI=8.27",
        "supports=[0.6, 0.8]",
        "tip_mass=0.05",
    ]


@pytest.mark.parametrize("item", ["supports=[0.6, true]", "supports=[0.6", "supports=['a']", "EI=[8.27]x", "EI"])
def test_what_is_neither_a_number_nor_a_list_of_numbers_is_refused(item):
    with pytest.raises(ModelError, match="expected SLOT=NUMBER or SLOT=\\[NUMBER, ...\\]|slot 'EI'"):
        parse_overrides([item])


def test_simulate_set_and_a_plant_file_give_the_plant_a_scenario_would(tmp_path, capsys):
    # The reference: the plant made from the same frame with the override as a mapping, as
    # scenarios pass it. An intermediate support at 0.6 m raises the cantilever's first mode
    # from 2.47 Hz to well above (a propped cantilever of 0.6 m with an overhang).
    reference = make_plant(KB, "ClFree", {"supports": [0.6]})
    free = make_plant(KB, "ClFree")
    f_ref = modal_response(reference.spec, 1).omega[0]
    assert f_ref > 3 * modal_response(free.spec, 1).omega[0]
    out = tmp_path / "sup.npz"
    assert main(["simulate", "ClFree", "--set", "supports=[0.6]", "--duration", "2", "-o", str(out)]) == 0
    capsys.readouterr()
    assert read_measurement(out).plant.frame == "ClFree"
    plant_file = tmp_path / "plant.toml"
    plant_file.write_text('frame = "ClFree"\n[overrides]\nsupports = [0.6]\n', encoding="utf-8")
    loaded = load_plant(plant_file, KB)
    assert loaded.spec.supports == reference.spec.supports
    assert modal_response(loaded.spec, 1).omega[0] == pytest.approx(f_ref, rel=1e-12)


def test_a_bad_list_in_a_plant_file_is_one_located_line(tmp_path, capsys):
    plant_file = tmp_path / "plant.toml"
    plant_file.write_text('frame = "ClFree"\n[overrides]\nsupports = [0.6, "x"]\n', encoding="utf-8")
    assert main(["simulate", str(plant_file), "-o", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{plant_file}:3: overrides: slot 'supports")
    assert not (tmp_path / "x.npz").exists()
