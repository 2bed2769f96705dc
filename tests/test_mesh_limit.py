"""One mesh limit, MAX_ELEMENTS, for knowledge files, plant files, slot overrides and the CLI's options."""

import pytest
from pydantic import ValidationError

from cmr_kb.cli import main
from cmr_kb.errors import CmrKbError, InputFormatError
from cmr_kb.kb.schema import MAX_ELEMENTS, FrameSlots
from cmr_kb.measure import load_plant
from cmr_kb.structures.spec import check_overrides


def test_the_limit_itself_is_accepted_everywhere(tmp_path, beams_kb):
    plant_file = tmp_path / "plant.toml"
    plant_file.write_text(f'frame = "ClMass"\nelements = {MAX_ELEMENTS}\n')
    assert FrameSlots(elements=MAX_ELEMENTS).elements == MAX_ELEMENTS
    check_overrides({"elements": MAX_ELEMENTS})
    assert load_plant(plant_file, beams_kb).spec.elements == MAX_ELEMENTS


def test_one_element_more_is_refused_everywhere(tmp_path, capsys, beams_kb):
    n = MAX_ELEMENTS + 1
    plant_file = tmp_path / "plant.toml"
    plant_file.write_text(f'frame = "ClMass"\nelements = {n}\n')
    with pytest.raises(ValidationError):
        FrameSlots(elements=n)
    with pytest.raises(CmrKbError):
        check_overrides({"elements": n})
    with pytest.raises(InputFormatError):
        load_plant(plant_file, beams_kb)
    assert main(["design", "ClMass", "--plant-elements", str(n)]) == 2
    assert capsys.readouterr().err.strip() == f"cmr-kb: --plant-elements must be between 1 and {MAX_ELEMENTS}"
    with pytest.raises(SystemExit) as exit_info:  # argparse's own refusal of an option value
        main(["simulate", "ClMass", "--elements", str(n), "-o", str(tmp_path / "x.npz")])
    assert exit_info.value.code == 2 and f"between 1 and {MAX_ELEMENTS}" in capsys.readouterr().err
