"""Shared fixtures: the shipped knowledge file and small hand-made ones."""

from pathlib import Path

import pytest

from cmr_kb.kb import DiscriminationNet, load_knowledge

ROOT = Path(__file__).resolve().parents[1]
BEAMS = ROOT / "knowledge" / "beams.toml"


@pytest.fixture(scope="session")
def beams_kb():
    return load_knowledge(BEAMS)


@pytest.fixture(scope="session")
def beams_net(beams_kb):
    return DiscriminationNet.from_knowledge(beams_kb)


@pytest.fixture
def beams_text():
    return BEAMS.read_text()
