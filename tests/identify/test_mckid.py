"""The MCKID export: symmetric M, C, K at NM sensor DOFs reproducing the identified modes.

References: the modes of the identified finite-element model (cmr_kb.structures),
against the eigensolution of the exported matrices by scipy.linalg.eigh and the
poles of the first-order form by numpy.linalg.eigvals.
"""

import numpy as np
import pytest
import scipy.linalg

from cmr_kb.errors import ModelError
from cmr_kb.identify import identify_parameters, mac
from cmr_kb.identify.mckid import reduced_model, write_reduced_model
from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.modal.packet import ModalPacket
from cmr_kb.structures.modal import solve_modes
from cmr_kb.structures.spec import spec_for_frame

KB = load_knowledge(default_knowledge_path())


@pytest.mark.parametrize("frame", ["ClMass", "PinFree", "SprgSupp"])
def test_reduced_model_reproduces_the_identified_modes(frame, tmp_path):
    truth = {"EI": 7.875 * 1.15, "rhoA": 0.405 * 0.9}
    sol = solve_modes(spec_for_frame(KB, frame, truth), 8)
    r = sol.rigid_body_modes
    x = KB.slot_values(frame)["sensors_x"]
    packet = ModalPacket.from_response(
        sol.omega[r : r + 4], sol.displacement_at(x)[:, r : r + 4].T, x, [0.02, 0.015, 0.01, 0.01]
    )
    fit = identify_parameters(KB, frame, packet)
    model = reduced_model(KB, frame, fit.parameters, sensors_x=x, damping=packet.damping)
    for A in (model.M, model.C, model.K):
        assert A.shape == (4, 4)
        np.testing.assert_array_equal(A, A.T)
    assert np.all(np.linalg.eigvalsh(model.K) > 0) and np.all(np.linalg.eigvalsh(model.M) > 0)
    lam, vec = scipy.linalg.eigh(model.K, model.M)
    np.testing.assert_allclose(np.sqrt(lam), packet.omega, rtol=1e-3)
    idx = [x.index(d) for d in model.dofs_x]
    for i in range(4):
        assert mac(vec[:, i], packet.shapes[i, idx]) >= 0.99
    # C carries the identified damping: poles -zeta w +- j w sqrt(1 - zeta^2).
    n = 4
    A = np.block(
        [[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(model.M, model.K), -np.linalg.solve(model.M, model.C)]]
    )
    poles = np.linalg.eigvals(A)
    poles = poles[poles.imag > 0]
    poles = poles[np.argsort(np.abs(poles))]
    np.testing.assert_allclose(-poles.real / np.abs(poles), packet.damping, rtol=1e-6)
    out = tmp_path / "mck.npz"
    write_reduced_model(model, out)
    with np.load(out) as data:
        assert set(data.files) >= {"M", "C", "K", "dofs_x"}
        np.testing.assert_array_equal(data["K"], model.K)


def test_too_few_sensors_is_refused():
    with pytest.raises(ModelError, match="at least 4 sensor positions"):
        reduced_model(KB, "ClFree", sensors_x=[0.5, 1.0])
