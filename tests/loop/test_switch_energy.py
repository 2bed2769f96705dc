"""No switch creates energy: every ordered pair of forms of each shipped knowledge file.

The energies are computed here from the full finite-element matrices, 1/2 v' M v + 1/2 u' K u,
never from modal sums: before from the old form's fields, after from the fields the new form
takes (all DOFs, :func:`carried_fields`) and from the kept-mode state the simulation goes on
with (:func:`carry_over`).
"""

import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from cmr_kb.kb import load_knowledge
from cmr_kb.loop.simulation import build_plant_form, carried_fields, carry_over

KNOWLEDGE = Path(__file__).resolve().parents[2] / "knowledge"
FILES = ("beams.toml", "lab_beams.toml")
SETTINGS = dict(sensing="disp-vel", pairs=1, damping_ratio=0.005, dt=1 / 500, modes_below_hz=225.0)
EPS = np.finfo(float).eps


@pytest.fixture(scope="module", params=FILES)
def shipped_forms(request):
    """Every form of the file (every frame but the root, which only holds what they share)."""
    kb = load_knowledge(KNOWLEDGE / request.param)
    return request.param, {name: build_plant_form(kb, name, {}, **SETTINGS) for name in kb.frames if name != kb.root}


def _state(form, rng, drift):
    """A knocked beam's state, dominated by the low modes; with ``drift`` a rigid-body
    displacement (0.05 in each rigid-body coordinate: about 0.05 rad about a pin) and velocity
    (0.5, about 0.5 rad/s) on top, where the form has rigid-body modes."""
    n = form.n_modes
    scale = 1 / (1 + np.arange(n)) ** 2
    z = np.concatenate([1e-3 * scale * rng.standard_normal(n), 1e-2 * scale * rng.standard_normal(n)])
    if drift:
        r = form.plant.solution.rigid_body_modes
        z[:r] += 0.05
        z[n : n + r] += 0.5
    return z


def _energy(form, u, v):
    return 0.5 * float(v @ form.M @ v) + 0.5 * float(u @ form.K @ u)


def _roundoff(form, u, v):
    """A bound [J] on the floating-point error of the energy of (u, v) and of a field solved with
    the form's matrices: 2 n eps (|M| |v|^2 + |K| |u|^2).  Evaluating x' A x errs by at most
    2 n eps |x|'|A||x| <= 2 n eps |A| |x|^2, and a backward-stable solve gives the exact
    solution of a system perturbed by n eps |A|, whose energy differs by the same order.  With a
    rigid-body drift this is large against the elastic energy, since K u is then a cancellation
    (measured: u' K u of a drifting free-free strip rounds by 1e-8 J)."""
    n = len(u)
    return 2 * n * EPS * (_norm(form, "M") * float(v @ v) + _norm(form, "K") * float(u @ u))


def _norm(form, which):
    cache = form.__dict__.setdefault("_test_norms", {})
    if which not in cache:
        cache[which] = float(np.linalg.norm(getattr(form, which), 2))
    return cache[which]


def _modal_defect(form, n=None):
    """|Phi' M Phi - I| and |Phi' K Phi - Omega^2| / omega_max^2 of the first n modes (all when
    None): how far the modal energy sums are from the finite-element energies, relative."""
    solution = form.plant.solution
    Phi = solution.vectors[:, :n]
    omega = solution.omega[: Phi.shape[1]]
    dm = np.abs(Phi.T @ form.M @ Phi - np.eye(Phi.shape[1])).max()
    dk = np.abs(Phi.T @ form.K @ Phi - np.diag(omega**2)).max() / max(float(omega[-1]) ** 2, 1.0)
    return float(Phi.shape[1] * max(dm, dk))


@pytest.mark.parametrize("drift", [False, True], ids=["elastic", "rigid-body-drift"])
def test_no_switch_between_shipped_forms_raises_the_energy(shipped_forms, drift):
    file, forms = shipped_forms
    rng = np.random.default_rng(22)
    checked, violations, worst = 0, [], 0.0
    for a, b in itertools.permutations(forms, 2):
        old, new = forms[a], forms[b]
        if old.M.shape != new.M.shape:
            continue  # fields carry over only between forms on one mesh
        if drift and not old.plant.solution.rigid_body_modes:
            continue  # no rigid-body motion to drift in
        z = _state(old, rng, drift)
        n = old.n_modes
        u, v = old.Phi @ z[:n], old.Phi @ z[n:]
        before = _energy(old, u, v)
        # The map itself, all DOFs: the bound of carry_over's Notes, to round-off.
        u_all, v_all = carried_fields(old, new, u, v)
        tol = _roundoff(old, u, v) + _roundoff(new, u_all, v_all)
        after_all = _energy(new, u_all, v_all)
        # The state the simulation goes on with (kept modes), from the full matrices again.
        z_new, account = carry_over(old, z, new)
        m = new.n_modes
        u_new, v_new = new.Phi @ z_new[:m], new.Phi @ z_new[m:]
        after = _energy(new, u_new, v_new)
        # Its bound goes through the modal sums (after <= before there, by construction): each side
        # is off the finite-element energy by the modes' orthonormality defect (kept modes).
        tol_kept = tol + (_modal_defect(old, n) + _modal_defect(new, m)) * before + _roundoff(new, u_new, v_new)
        worst = max(worst, after / before)
        if after_all > before + tol or after > before + tol_kept or account.after > account.before:
            violations.append((a, b, before, after_all, after, account.after, account.before))
        # The scaling against round-off may act only at the level of the modal sums' defect over
        # all the new form's modes: it is the map that keeps the energy down, not the scaling.
        assert 1 - account.scaled_by <= _modal_defect(new) + tol / before, (a, b, account.scaled_by)
        checked += 1
    assert checked >= (8 if file == "lab_beams.toml" else 30)
    assert not violations, violations
    assert worst < 1.0


LOCK = Path(__file__).with_name("lock.toml")


def test_the_run_json_shows_no_switch_raising_the_energy(capsys):
    """SMass -> ClSprg in the loop: the joint locks and the tip meets a spring while the link turns
    about its pin under the cantilever's gain (EST and Fixed keep it, so their links turn fastest:
    8.3 J at the switch under EST, measured).  Every method's switch keeps the energy down."""
    from cmr_kb.cli import main

    assert main(["run", str(LOCK), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["methods"]) == {"cmr", "est", "fixed"}
    for method, entry in doc["methods"].items():
        first, switch = entry["changes"]
        assert first["energy_before_j"] is None and first["energy_after_j"] is None
        assert (first["true_form"], switch["true_form"]) == ("SMass", "ClSprg")
        assert switch["reached"], method
        assert isinstance(switch["energy_before_j"], float) and isinstance(switch["energy_after_j"], float)
        assert 0 < switch["energy_after_j"] <= switch["energy_before_j"], method
        # The link is moving at the switch (the knocks and the turning), so the check has teeth.
        assert switch["energy_before_j"] > 1e-3, method


def test_the_shared_part_is_below_both_matrices_for_a_change_that_does_not_commute(beams_kb):
    """EI raised while the tip spring is let go (ClSprg at EI 7.875 -> ClFree at EI 9.0): the
    change is indefinite and not diagonal.  S <= K_o and S <= K_n in the Loewner order, checked
    by the least eigenvalue of each difference, to eigh's round-off (n eps |K|).  S itself is
    not quite semi-definite here (least eigenvalue -0.019 N/m against |K| = 1e8 N/m, measured),
    so carry_over's analytic bound does not strictly hold; the energy still falls (the tip
    spring's strain energy leaves), and the scaling guard would catch it if it did not."""
    from cmr_kb.loop.simulation import shared_part

    old = build_plant_form(beams_kb, "ClSprg", {"EI": 7.875}, **SETTINGS)
    new = build_plant_form(beams_kb, "ClFree", {"EI": 9.0}, **SETTINGS)
    S = shared_part(old.K, new.K)
    tol = len(S) * EPS * _norm(old, "K")
    assert np.linalg.eigvalsh(old.K - S).min() >= -tol
    assert np.linalg.eigvalsh(new.K - S).min() >= -tol
    change = np.linalg.eigvalsh(new.K - old.K)
    assert change.min() < -1.0 and change.max() > 1.0  # stiffness both leaves and joins
    z = _state(old, np.random.default_rng(5), drift=False)
    _, account = carry_over(old, z, new)
    assert account.after <= account.before


def test_a_carried_state_above_the_old_energy_is_scaled_down(beams_kb, monkeypatch):
    """The guard behind the analytic bound: fields that would carry more energy (here the map
    doubled) are scaled to the old energy, and the factor is reported."""
    import cmr_kb.loop.simulation as simulation

    old = build_plant_form(beams_kb, "ClFree", {}, **SETTINGS)
    new = build_plant_form(beams_kb, "ClMass", {}, **SETTINGS)
    z = _state(old, np.random.default_rng(6), drift=False)
    _, plain = simulation.carry_over(old, z, new)
    doubled = simulation.carried_fields
    monkeypatch.setattr(simulation, "carried_fields", lambda *a: tuple(2 * f for f in doubled(*a)))
    _, account = simulation.carry_over(old, z, new)
    assert account.after <= account.before
    assert account.after == pytest.approx(account.before, rel=1e-12)
    # Doubled fields hold 4x the energy the map leaves in the kept modes.
    assert account.scaled_by == pytest.approx(np.sqrt(plain.before / (4 * plain.after)), rel=1e-12)
    assert isinstance(account.scaled_by, float)
