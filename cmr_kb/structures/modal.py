"""Modal analysis of beam models and their responses at sensors.

The generalized symmetric eigenproblem K phi = omega^2 M phi is solved with
``scipy.linalg.eigh`` (dense) or, on fine meshes, ``scipy.sparse.linalg.eigsh``
in shift-invert mode (the matrices are banded: 4 non-zeros a row); the
eigenvectors come back mass-normalized, phi' M phi = I.  Rigid-body modes (pinned-free, free-free) appear as
eigenvalues at zero and are counted apart from the elastic modes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Iterable

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.linalg
from numpy.typing import ArrayLike

from cmr_kb.errors import ModelError
from cmr_kb.kb.physics import eigen_scale_problem
from cmr_kb.structures.beam_fe import BeamAssembly, assemble, hermite_shape, locate
from cmr_kb.structures.spec import BeamSpec
from cmr_kb.threads import with_single_blas_thread

__all__ = [
    "expected_rigid_body_modes",
    "stiffness_holds_rigid_motion",
    "solve_modes_below",
    "LOWEST_ELASTIC_HZ",
    "ModalSolution",
    "ModalResponse",
    "solve_modes",
    "modal_response",
    "clear_response_cache",
    "RIGID_BODY_TOLERANCE",
    "SPARSE_FROM_ELEMENTS",
    "EIGENSOLVERS",
    "check_solvable",
]

#: A mode whose omega^2 is below this fraction of EI / (rhoA L^4) is a rigid-body mode.
RIGID_BODY_TOLERANCE = 1e-6
#: A model whose first elastic frequency is below this [Hz] is refused: one cycle in
#: eleven days is no vibration a modal test or a controller can work with.
LOWEST_ELASTIC_HZ = 1e-6
#: From this many elements on, the few lowest modes come from a sparse shift-invert
#: Lanczos solve instead of the dense one. Measured by benchmarks/fe.py (one BLAS
#: thread, 8 modes, median CPU per solve of the cantilever with a 40 g tip mass, on
#: the 2-core machine at load 6.6): dense / sparse 1.23 / 3.49 ms at 40 elements,
#: 3.22 / 4.73 at 80, 7.32 / 5.58 at 120, 11.7 / 8.56 at 160 (ARPACK's set-up
#: dominates on small meshes). The two agree to 6e-12 relative in omega at 40
#: elements and 3.5e-10 at 80; from 120 on they differ by up to 9e-9 (1.0e-7 on
#: mode 1 of the pinned-free beam at 160, tests/structures/test_eigensolver.py), and both
#: are that far from the exact eigenvalues of the same matrices (a long-double
#: refinement, which matches the analytic simply supported beam to 1e-10): the dense
#: solve is off by 1.5e-8 (120 elements) to 1.4e-7 (160) on mode 1 of a spring-root
#: beam, the sparse one by 5.3e-9 to 1.4e-7. The shipped files mesh 20-24 elements
#: and their simulated plants 4x that, so none of their results changes.
SPARSE_FROM_ELEMENTS = 120
#: The eigen-solvers :func:`solve_modes` may be told to use ("auto" chooses by size).
EIGENSOLVERS = ("auto", "dense", "sparse")


def expected_rigid_body_modes(spec: BeamSpec) -> int:
    """How many rigid-body modes (w = a + b x) the beam's hard supports leave free: 2 minus
    the rank of the constraints on (a, b) -- a held displacement at x gives (1, x), a held
    slope (0, 1). Springs are left out: a soft one legitimately gives a near-rigid mode."""
    rows = []
    for end, x in (("left", 0.0), ("right", spec.length)):
        kind = getattr(spec, end)
        if kind in ("clamped", "pinned"):
            rows.append((1.0, x))
        if kind in ("clamped", "sliding"):
            rows.append((0.0, 1.0))
    rows += [(1.0, x) for x in spec.supports]
    if not rows:
        return 2
    return 2 - int(np.linalg.matrix_rank(np.array(rows) / np.array([1.0, max(spec.length, 1e-300)])))


def stiffness_holds_rigid_motion(spec: BeamSpec) -> bool:
    """Whether K is positive definite on the free DOFs: the supports and the springs of
    positive stiffness restrain both rigid motions w = a + b x (a spring of stiffness k
    at x restrains (1, x), a rotational one (0, 1); a held DOF as in
    :func:`expected_rigid_body_modes`). Soft springs count: K is then still definite."""
    rows = []
    for end, x in (("left", 0.0), ("right", spec.length)):
        kind = getattr(spec, end)
        if kind in ("clamped", "pinned") or (kind == "spring" and getattr(spec, f"{end}_k") > 0):
            rows.append((1.0, x))
        if kind in ("clamped", "sliding") or (kind == "spring" and getattr(spec, f"{end}_kr") > 0):
            rows.append((0.0, 1.0))
    rows += [(1.0, x) for x in spec.supports]
    for x, k, kr in spec.springs:
        if k > 0:
            rows.append((1.0, x))
        if kr > 0:
            rows.append((0.0, 1.0))
    if not rows:
        return False
    return int(np.linalg.matrix_rank(np.array(rows) / np.array([1.0, max(spec.length, 1e-300)]))) == 2


@dataclass(frozen=True)
class ModalSolution:
    """Modes of a beam model, all DOFs.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Natural frequencies [rad/s], ascending; rigid-body modes are 0.
    vectors : ndarray, shape (n_dof, n)
        Mass-normalized mode shapes on all DOFs (constrained DOFs are 0).
    rigid_body_modes : int
        How many of the leading modes are rigid-body modes.
    assembly : BeamAssembly
        The assembled model.
    """

    omega: np.ndarray
    vectors: np.ndarray
    rigid_body_modes: int
    assembly: BeamAssembly

    @property
    def spec(self) -> BeamSpec:
        return self.assembly.spec

    def _interpolate(self, x: np.ndarray, derivative: bool) -> np.ndarray:
        spec = self.spec
        h = spec.length / spec.elements
        if len(x) == 0:
            return np.empty((0, self.vectors.shape[1]))
        # All positions at once: a shape-function call per sensor would cost a fifth of the CPU
        # of an exhaustive search over 1,099 models (20 elements, 7 sensors).
        located = [locate(float(xg), spec.length, spec.elements) for xg in x]
        elements = np.array([e for e, _ in located])
        N, dN = hermite_shape(np.array([xi for _, xi in located]), h)
        dofs = 2 * elements[:, None] + np.arange(4)[None, :]
        return np.einsum("kd,kdm->km", dN if derivative else N, self.vectors[dofs])

    def displacement_at(self, x: ArrayLike) -> np.ndarray:
        """Mode shape values w_i(x) [m per unit modal coordinate], shape (len(x), n)."""
        return self._interpolate(np.atleast_1d(np.asarray(x, dtype=float)), derivative=False)

    def slope_at(self, x: ArrayLike) -> np.ndarray:
        """Mode shape slopes dw_i/dx (x) [rad per unit modal coordinate], shape (len(x), n)."""
        return self._interpolate(np.atleast_1d(np.asarray(x, dtype=float)), derivative=True)


def check_solvable(spec: BeamSpec) -> float:
    """The beam's eigenvalue scale EI / (rhoA L^4) [1/s^2], refused when it is beyond double
    precision (no eigen-solution of the beam can then be computed).

    Raises
    ------
    ModelError
        The scale is not a positive finite number (rhoA = 1e-300, EI = 1e308).
    """
    problem = eigen_scale_problem(spec.EI, spec.rhoA, spec.length)
    if problem is not None:
        raise ModelError(problem[1])
    scale = spec.EI / (spec.rhoA * spec.length**4)
    return float(scale)


# One BLAS thread (threads.py): identification solves hundreds of these small problems
# outside any other limit. Identifying a packet on the shipped file meshed with 160
# elements took 4.6 s CPU with the default two threads under load against 0.17 s with
# one (benchmarks/fe.py, OPENBLAS_NUM_THREADS=1 against the default); the limit costs
# 15 us a call.
@with_single_blas_thread
def solve_modes(spec: BeamSpec, n_modes: int, eigensolver: str = "auto") -> ModalSolution:
    """The first ``n_modes`` modes of a beam, rigid-body modes included.

    Parameters
    ----------
    spec : BeamSpec
        The beam.
    n_modes : int
        How many modes (clipped to the number of free DOFs).
    eigensolver : {"auto", "dense", "sparse"}
        "auto": sparse shift-invert from :data:`SPARSE_FROM_ELEMENTS` elements on
        (when at most a quarter of the free DOFs are asked for), dense below.
    """
    if n_modes < 1:
        raise ModelError("n_modes must be >= 1")
    if eigensolver not in EIGENSOLVERS:
        raise ModelError(f"eigensolver must be one of {', '.join(EIGENSOLVERS)}, not {eigensolver!r}")
    scale = check_solvable(spec)
    asm = assemble(spec)
    Kf, Mf = asm.K_free, asm.M_free
    n_free = Kf.shape[0]
    n = min(n_modes, n_free)
    # Solve M q = mu (K + sigma M) q and take the largest mu = 1 / (omega^2 + sigma).
    # eigh(K, M) would carry an absolute error of eps * max(K / M), which a stiff
    # end spring on a rotational DOF (whose consistent mass is ~h^3) makes large
    # enough to spoil the lowest modes; here they are the dominant eigenvalues
    # and come out with relative accuracy.  The shift sigma = EI / (rhoA L^4)
    # keeps K + sigma M positive definite when the beam can move as a rigid body;
    # where the supports and springs hold it, K is definite and sigma = 0 is taken:
    # against a long-double Rayleigh quotient of the same matrices, mode 1 of the
    # cantilever comes out 1.0e-8 off with sigma = 0 against 1.7e-7 with the shift at
    # 160 elements (8.3e-9 against 5.1e-7 at 320, 4.5e-5 against 6.6e-4 at 2000), a
    # spring-root beam 3.1e-9 against 2.9e-7 (160), at the same CPU time
    # (tests/structures/test_shift.py, benchmarks/fe.py).
    sigma = 0.0 if stiffness_holds_rigid_motion(spec) else scale
    sparse = eigensolver == "sparse" or (
        eigensolver == "auto" and spec.elements >= SPARSE_FROM_ELEMENTS and 4 * n <= n_free
    )
    if sparse and n >= n_free - 1:
        sparse = False  # ARPACK needs k < n_free - 1
    try:
        lam, q = _lowest(Kf, Mf, n, sigma, sparse)
    except (np.linalg.LinAlgError, ValueError, RuntimeError) as exc:
        if sigma == 0.0:
            # K definite in exact arithmetic but not to round-off (a spring of 1e-300 N/m):
            # the shift makes K + sigma M definite.
            try:
                lam, q = _lowest(Kf, Mf, n, scale, sparse)
            except (np.linalg.LinAlgError, ValueError, RuntimeError) as again:
                raise ModelError(f"eigenvalue problem failed: {again}") from None
        else:
            raise ModelError(f"eigenvalue problem failed: {exc}") from None
    return _solution(spec, asm, lam, q, scale)


@with_single_blas_thread
def solve_modes_below(spec: BeamSpec, omega_max: float) -> ModalSolution:
    """Every mode of a beam with omega < ``omega_max`` [rad/s], rigid-body modes included,
    and a few above it.

    Below :data:`SPARSE_FROM_ELEMENTS` elements it is ``solve_modes`` of every free DOF
    (the dense solve gives them all at the cost of a few). From there on the lowest
    modes come from the sparse solve, asked for the number a uniform beam has below
    omega_max (beta_n L ~ n pi, omega_n = beta_n^2 sqrt(EI / rhoA), Eq. 8-19 of the
    reference values), twice as many until the highest one found reaches omega_max: a
    2000-element plant sampled for its first ten modes then costs the solve of those
    modes instead of all 4,002 (benchmarks/fe.py, ``simulate``).

    Parameters
    ----------
    spec : BeamSpec
        The beam.
    omega_max : float
        The highest frequency of interest [rad/s] (``simulate`` takes 0.45 fs).
    """
    n_all = 2 * (spec.elements + 1)
    if spec.elements < SPARSE_FROM_ELEMENTS or not np.isfinite(omega_max):
        return solve_modes(spec, n_all)
    check_solvable(spec)
    n_free = assemble(spec).K_free.shape[0]
    stiffest = max([1.0, *spec.EI_zones]) * spec.EI
    lightest = min([1.0, *spec.rhoA_zones]) * spec.rhoA
    guess = spec.length / np.pi * (max(omega_max, 0.0) ** 2 * lightest / stiffest) ** 0.25
    k = int(min(max(2 * guess + 8, 8), n_all))
    while True:
        if 4 * k > n_free:
            return solve_modes(spec, n_all, "dense")
        sol = solve_modes(spec, k, "sparse")
        if sol.omega[-1] >= omega_max:
            return sol
        k *= 2


def _lowest(Kf: np.ndarray, Mf: np.ndarray, n: int, sigma: float, sparse: bool) -> tuple[np.ndarray, np.ndarray]:
    """The ``n`` lowest eigenpairs of Kf q = lambda Mf q, dense or sparse, shift ``sigma``."""
    n_free = Kf.shape[0]
    with np.errstate(all="ignore"):
        if sparse:
            return _sparse_lowest(Kf, Mf, n, sigma)
        mu, q = scipy.linalg.eigh(Mf, Kf + sigma * Mf, subset_by_index=[n_free - n, n_free - 1])
        mu, q = mu[::-1], q[:, ::-1]
        return 1.0 / mu - sigma, q


def _solution(spec: BeamSpec, asm: BeamAssembly, lam: np.ndarray, q: np.ndarray, scale: float) -> ModalSolution:
    """Mass-normalized, checked and sign-fixed modes of ``asm`` from eigenpairs (lam, q)."""
    Mf = asm.M_free
    with np.errstate(all="ignore"):
        q = q / np.sqrt(np.einsum("ij,ij->j", q, Mf @ q))
    if not (np.all(np.isfinite(lam)) and np.all(np.isfinite(q))):
        raise ModelError(
            "the eigen-solution is not finite: the slot values are too far apart in scale "
            f"(EI = {spec.EI:g}, rhoA = {spec.rhoA:g}, tip_mass = {spec.tip_mass:g})"
        )
    rigid = lam < RIGID_BODY_TOLERANCE * scale
    lam = np.where(rigid, 0.0, lam)
    expected = expected_rigid_body_modes(spec)
    if int(rigid.sum()) > expected:
        # A clamped beam cannot move as a rigid body; a solver that says it does has lost
        # its accuracy (tip_mass = 1e9 on a 0.4 kg beam: lambda_1 drowns in the round-off
        # of the shift sigma). Passing the mode on would design for a mode that is not there.
        raise ModelError(
            f"the eigen-solution has lost its accuracy: a beam held against rigid motion "
            f"({expected} rigid-body mode(s) possible) came out with {int(rigid.sum())}; the masses "
            f"are too far apart in scale (rhoA = {spec.rhoA:g} kg/m over length = {spec.length:g} m, tip_mass = "
            f"{spec.tip_mass:g} kg, point masses {sum(m for _, m, _ in spec.masses):g} kg)"
        )
    elastic = np.sqrt(lam[~rigid]) / (2 * np.pi)
    if elastic.size and elastic[0] < LOWEST_ELASTIC_HZ:
        raise ModelError(
            f"the first elastic frequency is {elastic[0]:.3g} Hz, below {LOWEST_ELASTIC_HZ:g} Hz: "
            f"not a structure that vibrates (EI = {spec.EI:g}, rhoA = {spec.rhoA:g}, "
            f"length = {spec.length:g})"
        )
    vectors = asm.expand(q)
    # A fixed sign convention (largest DOF displacement positive) makes shapes reproducible.
    w = vectors[0::2]
    idx = np.argmax(np.abs(w), axis=0)
    signs = np.sign(w[idx, np.arange(w.shape[1])])
    signs[signs == 0] = 1.0
    vectors = vectors * signs
    return ModalSolution(np.sqrt(lam), vectors, int(rigid.sum()), asm)


def _sparse_lowest(Kf: np.ndarray, Mf: np.ndarray, n: int, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """The ``n`` lowest eigenpairs of Kf q = lambda Mf q by shift-invert Lanczos (ARPACK).

    The operator is (Kf + sigma Mf)^-1 Mf, the one the dense solve uses: its largest
    eigenvalues 1 / (lambda + sigma) are the lowest modes, found to relative accuracy.
    Kf and Mf may be dense or sparse.
    A fixed start vector makes the result the same on every run (ARPACK's own is random).
    """
    K = scipy.sparse.csc_matrix(Kf)
    M = scipy.sparse.csc_matrix(Mf)
    v0 = np.random.default_rng(0).standard_normal(Kf.shape[0])
    lam, q = scipy.sparse.linalg.eigsh(K, k=n, M=M, sigma=-sigma, which="LM", v0=v0, tol=0.0)
    order = np.argsort(lam)
    return lam[order], q[:, order]


@dataclass(frozen=True)
class ModalResponse:
    """The response of a model for a parameter set: (omega_i, phi_i at the sensors).

    Attributes
    ----------
    omega : ndarray, shape (n,)
        Elastic natural frequencies [rad/s], ascending.
    shapes : ndarray, shape (n, n_sensors)
        Mass-normalized elastic mode shapes at the sensors, one row per mode.
    sensors_x : tuple of float
        Sensor positions [m].
    rigid_body_modes : int
        Rigid-body modes left out of ``omega``.
    damping_ratio : float
        Modal damping of the model.
    """

    omega: np.ndarray
    shapes: np.ndarray
    sensors_x: tuple[float, ...]
    rigid_body_modes: int
    damping_ratio: float

    @property
    def freq_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)


@lru_cache(maxsize=4096)
def _cached_response(spec: BeamSpec, sensors_x: tuple[float, ...], n_modes: int) -> ModalResponse:
    # Rigid-body modes come first; at most 2 of them for a beam in the plane.
    sol = solve_modes(spec, n_modes + 2)
    r = sol.rigid_body_modes
    omega = sol.omega[r : r + n_modes]
    shapes = sol.displacement_at(sensors_x)[:, r : r + n_modes].T if sensors_x else np.zeros((len(omega), 0))
    omega.setflags(write=False)
    shapes.setflags(write=False)
    return ModalResponse(omega, shapes, sensors_x, r, spec.damping_ratio)


def modal_response(spec: BeamSpec, n_modes: int, sensors_x: Iterable[float] | None = None) -> ModalResponse:
    """The first ``n_modes`` elastic modes of a model at the sensors, cached.

    The cache key is the full :class:`BeamSpec` (model form and parameter set),
    the sensor positions and the number of modes, so each (model, parameter
    set) is solved once.

    Parameters
    ----------
    spec : BeamSpec
        Model and parameter set.
    n_modes : int
        Number of elastic modes.
    sensors_x : sequence of float, optional
        Sensor positions [m]; the spec's own sensors when omitted.
    """
    sensors = tuple(float(x) for x in (spec.sensors_x if sensors_x is None else sensors_x))
    return _cached_response(spec, sensors, int(n_modes))


def clear_response_cache() -> None:
    """Forget every cached response."""
    _cached_response.cache_clear()
