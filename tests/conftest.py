"""Shared fixtures: the shipped knowledge file and small hand-made ones."""

from pathlib import Path

import pytest

from cmr_kb.kb import DiscriminationNet, load_knowledge
from cmr_kb.tui_package import import_tui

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
