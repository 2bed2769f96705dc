"""Zonal stiffness and mass: EI_zones / rhoA_zones slots in the FE and EI@zoneK parameters.

References: an assembly with a zone factor equals one whose elements carry
that EI directly (element by element); sixth-order differences for the
sensitivities; the truth set here for the identification.
"""

import numpy as np
import pytest

from cmr_kb.identify import identify_cycle, identify_parameters, load_identified
from cmr_kb.identify.sensitivity import modal_sensitivities
from cmr_kb.kb import default_knowledge_path, parse_knowledge
from cmr_kb.measure.plant import make_plant
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.beam_fe import assemble, element_stiffness
from cmr_kb.structures.modal import modal_response, solve_modes
from cmr_kb.structures.spec import BeamSpec, spec_for_frame

ZONAL = (
    default_knowledge_path()
    .read_text()
    .replace("EI = { scale = [0.5, 2.0] }", "EI = { scale = [0.5, 2.0], zones = 4 }", 1)
)
KB = parse_knowledge(ZONAL)


def test_zone_factors_scale_their_elements():
    spec = BeamSpec(length=1.0, EI=2.0, rhoA=1.0, elements=8, left="clamped", EI_zones=(1.0, 0.5))
    K = assemble(spec).K
    h = 1.0 / 8
    expected = np.zeros_like(K)
    for e in range(8):
        expected[2 * e : 2 * e + 4, 2 * e : 2 * e + 4] += element_stiffness(2.0 if e < 4 else 1.0, h)
    np.testing.assert_allclose(K, expected, rtol=1e-14)


def test_zone_sensitivity_against_sixth_order_differences():
    spec = BeamSpec(
        length=1.0,
        EI=7.875,
        rhoA=0.405,
        elements=24,
        left="clamped",
        sensors_x=(0.25, 0.5, 1.0),
        EI_zones=(1.0, 0.8, 1.0),
        rhoA_zones=(1.0, 1.0, 1.3),
    )
    for name, slot, k in (("EI@zone2", "EI_zones", 1), ("rhoA@zone3", "rhoA_zones", 2)):
        sens = modal_sensitivities(spec, [name], 4)
        base = spec.EI if slot == "EI_zones" else spec.rhoA
        h = 1e-3
        coef = {-3: -1 / 60, -2: 3 / 20, -1: -3 / 4, 1: 3 / 4, 2: -3 / 20, 3: 1 / 60}
        dl = 0.0
        for j, c in coef.items():
            f = list(getattr(spec, slot))
            f[k] += j * h
            sol = solve_modes(spec.with_changes(**{slot: tuple(f)}), 4)
            dl = dl + c * sol.omega**2 / (h * base)
        np.testing.assert_allclose(sens.d_lambda[:, 0], dl, rtol=1e-6)


def test_a_soft_zone_is_found_with_mass_normalized_shapes():
    truth = {"EI_zones": [1.0, 0.75, 1.0, 1.0], "elements": 80}
    r = modal_response(spec_for_frame(KB, "ClFree", truth), 4)
    packet = ModalPacket.from_response(r.omega, r.shapes, r.sensors_x)
    fit = identify_parameters(KB, "ClFree", packet, mass_normalized=True)
    assert set(fit.free) == {"EI@zone1", "EI@zone2", "EI@zone3", "EI@zone4", "rhoA"}
    expected = {"EI@zone1": 7.875, "EI@zone2": 0.75 * 7.875, "EI@zone3": 7.875, "EI@zone4": 7.875}
    for name, value in expected.items():
        assert fit.parameters[name] == pytest.approx(value, rel=0.005)
        assert fit.identifiable[name]
    # The zone values are slot overrides every consumer takes.
    plant = make_plant(KB, "ClFree", fit.parameters)
    assert plant.spec.elements == 80 and plant.spec.EI_zones[1] == pytest.approx(0.75, rel=0.005)


def test_identified_file_with_zones_loads(tmp_path):
    path = tmp_path / "id.json"
    path.write_text('{"model": "ClFree", "parameters": {"EI@zone2": 6.0, "rhoA": 0.41}}')
    identified = load_identified(path, KB)
    assert identified.parameters == {"EI@zone2": 6.0, "rhoA": 0.41}


def test_cycle_with_zones():
    truth = {"EI_zones": [1.0, 1.0, 0.8, 1.0], "elements": 80}
    r = modal_response(spec_for_frame(KB, "ClSupp", truth), 4)
    packet = ModalPacket.from_response(r.omega, r.shapes, r.sensors_x)
    result = identify_cycle(KB, packet, mass_normalized=True)
    assert result.model == "ClSupp" and result.converged
    assert result.parameters["EI@zone3"] == pytest.approx(0.8 * 7.875, rel=0.01)


def test_zones_are_validated(tmp_path):
    from cmr_kb.errors import KnowledgeFileError

    bad = ZONAL.replace("zones = 4", "zones = 40")
    with pytest.raises(KnowledgeFileError, match="40 zones but frame ClFree only 20 elements"):
        parse_knowledge(bad, "zonal.toml")
    bad = ZONAL.replace(
        "damping_ratio = { bounds = [0.0005, 0.1] }", "damping_ratio = { bounds = [0.0005, 0.1], zones = 2 }"
    )
    with pytest.raises(KnowledgeFileError, match="zones apply to EI and rhoA only"):
        parse_knowledge(bad, "zonal.toml")
