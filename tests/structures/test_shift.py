"""The eigen-solver's shift for held beams, and the solve of the modes below a frequency.

References: the analytic cantilever (beta_n L roots, reference_values.py); a long-double
Rayleigh quotient of the computed vectors on the same matrices (second order in the
vector's error, so far closer to the exact eigenvalue than the double solve); the dense
generalized eigh of every mode.
"""

import numpy as np
import pytest

from cmr_kb.structures import BeamSpec, assemble, modal

from .reference_values import LAMBDA

EI, RHOA = 7.875, 0.405


def _spec(elements, **kw):
    return BeamSpec(length=1.0, EI=EI, rhoA=RHOA, elements=elements, sensors_x=(0.5,), **kw)


def _long_double_rayleigh(spec, sol):
    asm = assemble(spec)
    q = sol.vectors[asm.free].astype(np.longdouble)
    K, M = asm.K_free.astype(np.longdouble), asm.M_free.astype(np.longdouble)
    return np.einsum("ij,ij->j", q, K @ q) / np.einsum("ij,ij->j", q, M @ q)


@pytest.mark.parametrize(
    "kw, held",
    [
        (dict(left="clamped"), True),
        (dict(left="pinned", right="pinned"), True),
        (dict(left="pinned"), False),
        (dict(), False),
        (dict(left="spring", left_k=2e4, left_kr=40.0), True),
        (dict(left="spring", left_k=2e4, left_kr=0.0), False),
        (dict(left="spring", left_k=2.0, left_kr=0.0, right="spring", right_k=1.0), True),
        (dict(left="pinned", springs=((0.5, 10.0, 0.0),)), True),
        (dict(supports=(0.3,)), False),
        (dict(supports=(0.3, 0.8)), True),
    ],
)
def test_held_models_are_recognized(kw, held):
    assert modal.stiffness_holds_rigid_motion(_spec(20, **kw)) is held


@pytest.mark.parametrize("elements", [160, 320])
@pytest.mark.parametrize("solver", ["dense", "sparse"])
def test_cantilever_against_the_analytic_roots(elements, solver):
    # FE error O(h^4): 4e-7 on mode 1 at 20 elements, so < 2e-10 from 160 on; the roots are
    # given to 10 digits (5e-10 on omega). With the shift sigma = EI / (rhoA L^4) mode 1 was
    # 1.7e-7 (160) and 5.1e-7 (320) off; without it 1.0e-8 and 8.3e-9 (measured).
    sol = modal.solve_modes(_spec(elements, left="clamped"), 3, solver)
    exact = np.array(LAMBDA[("clamped", "free")][:3]) ** 2 * np.sqrt(EI / RHOA)
    np.testing.assert_allclose(sol.omega, exact, rtol=3e-8)


@pytest.mark.parametrize(
    "kw",
    [
        dict(left="clamped", tip_mass=0.04, tip_inertia=1e-4),
        dict(left="spring", left_k=2e4, left_kr=40.0),
        dict(left="clamped", right="spring", right_k=400.0),
    ],
)
def test_held_models_against_a_long_double_reference(kw):
    # Mode 1 at 320 elements, measured: 8.4e-9 (cantilever with tip), 1.0e-7 (spring root),
    # 1.0e-9 (spring tip) off; with the shift 5.3e-7, 9.3e-7, 5.1e-8.
    spec = _spec(320, **kw)
    sol = modal.solve_modes(spec, 4, "sparse")
    reference = _long_double_rayleigh(spec, sol).astype(float)
    np.testing.assert_allclose(sol.omega**2, reference, rtol=3e-7)


@pytest.mark.parametrize("elements", [40, 160])
@pytest.mark.parametrize("kw", [dict(left="clamped", tip_mass=0.04), dict(left="pinned"), dict()])
def test_modes_below_a_frequency_are_those_of_the_full_solve(elements, kw):
    spec = _spec(elements, **kw)
    full = modal.solve_modes(spec, 2 * (elements + 1), "dense")
    limit = 2 * np.pi * 400.0
    below = modal.solve_modes_below(spec, limit)
    wanted = np.sum(full.omega < limit)
    assert below.rigid_body_modes == full.rigid_body_modes
    assert len(below.omega) >= wanted and below.omega[-1] >= limit
    r = full.rigid_body_modes
    np.testing.assert_allclose(below.omega[r:wanted], full.omega[r:wanted], rtol=2e-7)
    xs = np.array([0.25, 0.5, 1.0])
    a, b = full.displacement_at(xs)[:, r:wanted], below.displacement_at(xs)[:, r:wanted]
    np.testing.assert_allclose(np.abs(b), np.abs(a), rtol=1e-5, atol=1e-6 * np.abs(a).max())
