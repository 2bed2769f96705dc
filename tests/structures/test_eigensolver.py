"""The eigen-solver chosen by mesh size, the reduction by index slicing, the one-scatter assembly.

References: the analytic simply supported beam, omega_n = (n pi / L)^2 sqrt(EI / rhoA);
the dense generalized eigh; the reduction T'KT and the element loop written out here.
"""

import numpy as np
import pytest

from cmr_kb.errors import ModelError
from cmr_kb.structures import BeamSpec, assemble, modal
from cmr_kb.structures.beam_fe import element_mass, element_stiffness
from cmr_kb.structures.mac import mac

EI, RHOA = 7.875, 0.405  # the shipped link (knowledge/beams.toml)

FAMILIES = [
    dict(left="pinned", right="pinned"),
    dict(left="clamped", tip_mass=0.04, tip_inertia=1e-4),
    dict(left="spring", left_k=2e4, left_kr=40.0, right="pinned"),
    dict(left="pinned"),  # one rigid-body mode
    dict(left="clamped", right="spring", right_k=400.0, EI_zones=(1.0, 0.5, 2.0)),
]


def _spec(elements, **kw):
    return BeamSpec(length=1.0, EI=EI, rhoA=RHOA, elements=elements, sensors_x=(0.1, 0.4, 0.7, 1.0), **kw)


@pytest.mark.parametrize("elements,rtol", [(20, 1e-9), (40, 1e-9), (80, 1e-9), (120, 2e-7), (160, 2e-7)])
@pytest.mark.parametrize("family", range(len(FAMILIES)))
def test_sparse_matches_dense(elements, rtol, family):
    # Up to 80 elements the two solvers agree within 1e-9 (measured 5e-10 at most); from 120
    # on both carry a round-off of 1e-8 to 1e-7 on mode 1 (the long-double check in
    # modal.SPARSE_FROM_ELEMENTS' notes) and differ by up to 1.03e-7 (pinned-free, 160).
    spec = _spec(elements, **FAMILIES[family])
    dense = modal.solve_modes(spec, 8, "dense")
    sparse = modal.solve_modes(spec, 8, "sparse")
    assert dense.rigid_body_modes == sparse.rigid_body_modes
    r = dense.rigid_body_modes
    np.testing.assert_allclose(sparse.omega[r:], dense.omega[r:], rtol=rtol)
    np.testing.assert_array_equal(sparse.omega[:r], 0.0)
    # Mass-normalized, the same shapes at the sensors. Up to sign: the convention (largest
    # DOF displacement positive) is decided by round-off where two DOFs tie, as on the
    # symmetric simply supported beam, for either solver.
    xs = np.asarray(spec.sensors_x)
    for j in range(r, 8):
        a, b = dense.displacement_at(xs)[:, j], sparse.displacement_at(xs)[:, j]
        assert mac(a, b) == pytest.approx(1.0, abs=1e-9)
        np.testing.assert_allclose(b * np.sign(a @ b), a, rtol=1e-6, atol=1e-6 * np.max(np.abs(a)))
    asm = assemble(spec)
    q = sparse.vectors[asm.free] if asm.free is not None else asm.T.T @ sparse.vectors
    np.testing.assert_allclose(q.T @ asm.M_free @ q, np.eye(8), atol=1e-9)


@pytest.mark.parametrize("elements", [20, 160])
def test_auto_against_the_analytic_simply_supported_beam(elements):
    sol = modal.solve_modes(_spec(elements, left="pinned", right="pinned"), 4)
    exact = (np.arange(1, 5) * np.pi) ** 2 * np.sqrt(EI / RHOA)
    # O(h^4): 4e-7 (mode 1) to 1.5e-4 (mode 4) relative at 20 elements, so 3.7e-8 on mode 4
    # at 160 (measured 2.6e-8), where mode 1 carries a round-off of 9e-9.
    np.testing.assert_allclose(sol.omega, exact, rtol=2e-4 if elements == 20 else 5e-8)


def test_auto_chooses_by_size(monkeypatch):
    calls = []
    original = modal._sparse_lowest
    monkeypatch.setattr(modal, "_sparse_lowest", lambda *a: calls.append(1) or original(*a))
    modal.solve_modes(_spec(modal.SPARSE_FROM_ELEMENTS - 1, left="clamped"), 8)
    assert calls == []
    modal.solve_modes(_spec(modal.SPARSE_FROM_ELEMENTS, left="clamped"), 8)
    assert calls == [1]
    # Many modes of a fine mesh: the dense solve (ARPACK is for a few of many).
    modal.solve_modes(_spec(modal.SPARSE_FROM_ELEMENTS, left="clamped"), modal.SPARSE_FROM_ELEMENTS)
    assert calls == [1]


def test_unknown_eigensolver_refused():
    with pytest.raises(ModelError, match="eigensolver"):
        modal.solve_modes(_spec(20, left="clamped"), 4, "lapack")


@pytest.mark.parametrize(
    "kw", FAMILIES + [dict(left="clamped", supports=(0.5,)), dict(left="clamped", supports=(0.33,))]
)
def test_reduction_by_slicing_equals_the_product(kw):
    asm = assemble(_spec(36, **kw))  # x = 0.5 is a node of 36 elements, x = 0.33 is not
    T = asm.T
    np.testing.assert_array_equal(asm.K_free, T.T @ asm.K @ T)
    np.testing.assert_array_equal(asm.M_free, T.T @ asm.M @ T)
    q = np.random.default_rng(0).normal(size=(T.shape[1], 3))
    np.testing.assert_array_equal(asm.expand(q), T @ q)
    # A support between nodes needs the null-space basis: no index selection then.
    assert (asm.free is None) == (kw.get("supports") == (0.33,))


def test_assembly_equals_the_element_loop():
    spec = _spec(13, left="clamped", EI_zones=(1.0, 0.7, 1.3), rhoA_zones=(1.2, 0.9))
    asm = assemble(spec)
    h = spec.length / spec.elements
    K = np.zeros_like(asm.K)
    M = np.zeros_like(asm.M)
    fk, fm = spec.element_factors("EI"), spec.element_factors("rhoA")
    for e in range(spec.elements):
        s = slice(2 * e, 2 * e + 4)
        K[s, s] += fk[e] * element_stiffness(spec.EI, h)
        M[s, s] += fm[e] * element_mass(spec.rhoA, h)
    np.testing.assert_array_equal(asm.K, K)
    np.testing.assert_array_equal(asm.M, M)
