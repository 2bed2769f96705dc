"""Shared fixtures: the shipped knowledge file and small hand-made ones; the --golden and
--perturb-ulps options (see tests/roundoff.py)."""

from pathlib import Path

import pytest

from cmr_kb.kb import DiscriminationNet, load_knowledge
from cmr_kb.tui_package import import_tui

from .roundoff import Perturbation

# The app is imported as `cmr_kb_tui`, its installed name; from a checkout that
# name is given to the repository's tui/ folder here, before any test imports it.
import_tui()

ROOT = Path(__file__).resolve().parents[1]
BEAMS = ROOT / "knowledge" / "beams.toml"

#: A small valid knowledge file: a root, a clamped model and a loaded one (two levels).
MINIMAL_KNOWLEDGE = """\
[knowledge]
name = "mini"
characteristics = ["left", "tip_mass"]
modes = 2
epsilon = 0.1

[frames.Root]
length = 2.0
EI = 10.0
rhoA = 1.0
elements = 8
sensors_x = [1.0, 2.0]

[frames.Clamped]
is_a = "Root"
left = "clamped"

[frames.Loaded]
is_a = "Clamped"
tip_mass = 0.5
"""


@pytest.fixture(scope="session")
def beams_kb():
    return load_knowledge(BEAMS)


@pytest.fixture(scope="session")
def beams_net(beams_kb):
    return DiscriminationNet.from_knowledge(beams_kb)


@pytest.fixture
def beams_text():
    return BEAMS.read_text()


def pytest_addoption(parser):
    group = parser.getgroup("cmr-kb")
    group.addoption(
        "--golden",
        action="store_true",
        help="also run the tests marked golden, which compare with numbers recorded on one machine "
        "and hold only on the BLAS build that recorded them",
    )
    group.addoption(
        "--perturb-ulps",
        type=int,
        default=0,
        metavar="N",
        help="run only the tests that take the perturb fixture, with their numeric inputs "
        "multiplied by (1 + k eps), k a seeded random integer in [-N, N]; their verdicts "
        "must not change (see tests/roundoff.py)",
    )
    group.addoption(
        "--perturb-seed", type=int, default=0, metavar="S", help="the seed of --perturb-ulps (with each test's id)"
    )


def pytest_configure(config):
    if config.getoption("--perturb-ulps") < 0:
        raise pytest.UsageError("--perturb-ulps must be >= 0")
    if config.getoption("--perturb-ulps") and hasattr(config.option, "warn_unused_snapshots"):
        # The perturbed run pictures only the screens it can perturb; the other recorded
        # pictures are unused there by design, which must not fail the run.
        config.option.warn_unused_snapshots = True


def pytest_report_header(config):
    ulps = config.getoption("--perturb-ulps")
    if ulps:
        return f"numeric inputs perturbed by up to {ulps} ulps (seed {config.getoption('--perturb-seed')})"
    return None


def pytest_collection_modifyitems(config, items):
    """Leave out the goldens unless --golden; with --perturb-ulps, every test the perturbation cannot reach."""
    golden, ulps = config.getoption("--golden"), config.getoption("--perturb-ulps")
    keep, drop = [], []
    for item in items:
        left_out = ("golden" in item.keywords and not golden) or (
            ulps > 0 and "perturb" not in getattr(item, "fixturenames", ())
        )
        (drop if left_out else keep).append(item)
    if drop:
        config.hook.pytest_deselected(items=drop)
        items[:] = keep


@pytest.fixture
def perturb(request) -> Perturbation:
    """Perturb a test's numeric inputs under --perturb-ulps; the identity otherwise."""
    config = request.config
    return Perturbation(config.getoption("--perturb-ulps"), config.getoption("--perturb-seed"), request.node.nodeid)
