"""kb lint: the known indistinguishable pairs, with sensor layouts that can and cannot separate them."""

import subprocess
import sys

import numpy as np
import pytest

from cmr_kb.identify.lint import lint_knowledge, shared_frequency_equation
from cmr_kb.kb import parse_knowledge
from cmr_kb.structures import modal_response, spec_for_frame
from tests.conftest import ROOT


def space(ends: dict[str, tuple[str, str]], sensors: list[float]) -> str:
    frames = "\n".join(f'[frames.{n}]\nis_a = "Beam"\nleft = "{l}"\nright = "{r}"\n' for n, (l, r) in ends.items())
    return f"""[knowledge]
name = "pairs"
characteristics = [["left", "right"]]
modes = 4
frequency_weight = 1.0
shape_weight = 60.0
epsilon = 2.0
[frames.Beam]
length = 1.0
EI = 7.875
rhoA = 0.405
elements = 30
sensors_x = {sensors}
{frames}"""


def distinct(report):
    return {(f.severity, frozenset(f.models)) for f in report.findings if f.check == "distinct"}


# Clamped-pinned and free-pinned beams share the frequency equation tan(bL) = tanh(bL), and
# clamped-clamped and free-free beams cos(bL) cosh(bL) = 1 (Blevins, Formulas for Natural
# Frequency and Mode Shape, Table 8-1): their elastic frequencies coincide exactly.
PIN = {"ClPin": ("clamped", "pinned"), "FreePin": ("free", "pinned")}
CCFF = {"ClCl": ("clamped", "clamped"), "FreeFree": ("free", "free")}
FULL = [0.1, 0.25, 0.4, 0.55, 0.7, 0.85, 1.0]
NEAR_PIN = [0.6, 0.7, 0.8, 0.9]


def test_sensors_only_near_the_pin_cannot_separate_clamped_pinned_from_free_pinned():
    report = lint_knowledge(parse_knowledge(space(PIN, NEAR_PIN)))
    assert distinct(report) == {("error", frozenset(PIN))}
    assert report.errors >= 1
    remedy = next(f.remedy for f in report.findings if f.check == "distinct")
    x = float(remedy.split("near x = ")[1].split(" m")[0])
    assert x < 0.5  # the shapes differ on the half away from the pin


def test_sensors_over_the_span_separate_them_by_shapes_alone():
    report = lint_knowledge(parse_knowledge(space(PIN, FULL)))
    assert distinct(report) == {("warning", frozenset(PIN))}
    assert report.errors == 0


@pytest.mark.parametrize("sensors", [FULL, NEAR_PIN])
def test_clamped_clamped_and_free_free_share_their_frequencies(sensors):
    report = lint_knowledge(parse_knowledge(space(CCFF, sensors)))
    assert distinct(report) == {("warning", frozenset(CCFF))}


def test_the_shipped_space_has_no_errors_and_names_pinned_free_against_clamped_supported(beams_kb):
    report = lint_knowledge(beams_kb)
    assert report.errors == 0
    assert ("warning", frozenset({"PinFree", "ClSupp"})) in distinct(report)
    assert [s.level for s in report.levels] == [1, 2]
    assert report.least_separation == pytest.approx(min(s.smallest for s in report.levels), rel=0.05)


def test_kb_lint_exits_1_on_an_error(tmp_path):
    path = tmp_path / "pin.toml"
    path.write_text(space(PIN, NEAR_PIN))
    out = subprocess.run(
        [sys.executable, "-m", "cmr_kb", "--kb", str(path), "kb", "lint"], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 1, out.stderr
    assert "error: [distinct] the sensors cannot separate ClPin and FreePin" in out.stdout
    out = subprocess.run(
        [sys.executable, "-m", "cmr_kb", "kb", "lint", "--json"], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 0 and '"errors": 0' in out.stdout


# -- a cantilever with a tip mass against a pinned root held by a rotational spring ---------------
# Frequency equations, derived here from the boundary conditions of a uniform Euler-Bernoulli beam
# w = A cos(bx) + B sin(bx) + C cosh(bx) + D sinh(bx) (x in units of L, b = beta L):
# - clamped root, free tip with a point mass m, mu = m / (rhoA L) (Blevins, Table 8-1, case 6):
#   1 + cos b cosh b + mu b (cos b sinh b - sin b cosh b) = 0;
# - pinned root with a rotational spring kr (EI w''(0) = kr w'(0)), free tip, K = kr L / EI:
#   the determinant of w(0) = 0, w''(0) = K w'(0), w''(1) = w'''(1) = 0 in (B, C, D) with A = -C.
# Their roots coincide when K = 1 / mu; the test finds both sets independently, by bracketing.
MU = 0.02  # tip mass 2% of the beam's mass
EI, RHOA, LENGTH = 7.875, 0.405, 1.0


def _tip_mass_equation(b, mu):
    return 1 + np.cos(b) * np.cosh(b) + mu * b * (np.cos(b) * np.sinh(b) - np.sin(b) * np.cosh(b))


def _spring_hinge_equation(b, K):
    s, c, sh, ch = np.sin(b), np.cos(b), np.sinh(b), np.cosh(b)
    return np.linalg.det(np.array([[K, -2 * b, K], [-s, c + ch, sh], [-c, sh - s, ch]]))


def _roots(f, count=4):
    from scipy.optimize import brentq

    grid = np.linspace(0.1, 15.0, 3000)
    values = [f(b) for b in grid]
    found = [brentq(f, lo, hi) for lo, hi, vl, vh in zip(grid, grid[1:], values, values[1:]) if vl * vh < 0]
    return np.array(found[:count])


def dual_space(sensors):
    return f"""[knowledge]
name = "dual"
characteristics = [["left", "right", "tip_mass", "springs"]]
modes = 4
frequency_weight = 1.0
shape_weight = 60.0
epsilon = 2.0
[frames.Beam]
length = {LENGTH}
EI = {EI}
rhoA = {RHOA}
elements = 30
sensors_x = {sensors}
[frames.ClMass]
is_a = "Beam"
left = "clamped"
tip_mass = {MU * RHOA * LENGTH}
[frames.PinSpring]
is_a = "Beam"
left = "pinned"
springs = [{{x = 0.0, kr = {EI / (MU * LENGTH)}}}]
"""


ROOT_SENSORS = [0.05, 0.15, 0.25, 0.35]
TIP_SENSORS = [0.7, 0.8, 0.9, 1.0]


def test_tip_mass_and_spring_hinge_frequency_equations_coincide_and_the_models_follow_them():
    b_mass, b_spring = _roots(lambda b: _tip_mass_equation(b, MU)), _roots(lambda b: _spring_hinge_equation(b, 1 / MU))
    assert b_mass == pytest.approx(b_spring, rel=1e-9)
    assert _roots(lambda b: _spring_hinge_equation(b, 2 / MU))[0] > b_mass[0] * 1.001  # another K does not
    analytic = b_mass**2 * np.sqrt(EI / (RHOA * LENGTH**4))  # rad/s
    kb = parse_knowledge(dual_space(TIP_SENSORS))
    for name in ("ClMass", "PinSpring"):
        fe = modal_response(spec_for_frame(kb, name), 4).omega
        assert fe == pytest.approx(analytic, rel=2e-4), name
    assert "mu = 0.02" in shared_frequency_equation(kb, "ClMass", "PinSpring")


def test_sensors_near_the_root_cannot_separate_the_tip_mass_from_the_spring_hinge():
    report = lint_knowledge(parse_knowledge(dual_space(ROOT_SENSORS)))
    assert distinct(report) == {("error", frozenset({"ClMass", "PinSpring"}))}
    finding = next(f for f in report.findings if f.check == "distinct")
    assert "tip-mass ratio mu = 0.02" in finding.message and "1 / mu" in finding.message
    assert "J = 1.54 <= epsilon = 2" in finding.message


def test_sensors_near_the_tip_separate_them_by_shapes_alone():
    report = lint_knowledge(parse_knowledge(dual_space(TIP_SENSORS)))
    assert distinct(report) == {("warning", frozenset({"ClMass", "PinSpring"}))}
    # J = 2.73 separates them, though by little: epsilon = 2 exceeds half of it (Eq. 26), a finding of its own.
    assert report.least_separation == pytest.approx(2.73, abs=0.01)
    assert [f.check for f in report.findings if f.severity == "error"] == ["epsilon"]


def test_a_spring_off_the_dual_value_is_not_named_as_the_coincidence():
    kb = parse_knowledge(
        dual_space(TIP_SENSORS).replace(f"kr = {EI / (MU * LENGTH)}", f"kr = {2 * EI / (MU * LENGTH)}")
    )
    assert shared_frequency_equation(kb, "ClMass", "PinSpring") == ""
    assert distinct(lint_knowledge(kb)) == set()
