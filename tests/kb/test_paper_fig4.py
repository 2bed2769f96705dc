"""The paper's model space, knowledge/paper_fig4.toml: Fig. 4's tree as read, its analytic
frequencies, and what best-first search does on it."""

from __future__ import annotations

import numpy as np
import pytest

from cmr_kb.identify import identify_model
from cmr_kb.kb import load_knowledge, shipped_knowledge_dir
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import spec_for_frame

PAPER = shipped_knowledge_dir() / "paper_fig4.toml"


@pytest.fixture(scope="module")
def paper():
    return load_knowledge(PAPER)


def test_the_tree_is_fig_4_as_read(paper):
    parents = {name: paper.frames[name].parent for name in paper.candidates()}
    assert parents == {
        "SFree": "Beam",
        "ClFree": "Beam",
        "SprgFree": "Beam",
        "Supported": "Beam",
        "SprgSupp": "Beam",
        "ClSupp": "ClFree",
        "ClMass": "ClFree",
        "SMass": "SFree",
        "SMassLg": "SFree",
    }
    # Fig. 7's 16D is not in the paper's R.
    assert "ClSprg" not in paper.frames


def test_pinned_free_and_clamped_pinned_share_the_roots_of_tan_equal_tanh(paper):
    """SFree and ClSupp both have the elastic frequency equation tan(bL) = tanh(bL):
    bL = 3.926602, 7.068583, 10.210176, 13.351768 (Blevins, Table 8-1), w = (bL)^2 sqrt(EI / (rhoA L^4)).
    20 cubic Hermite elements put mode 4 (b h = 0.67) within about 1e-4 of the continuum
    (the error grows as (b h)^4); 1e-3 relative is the tolerance."""
    roots = np.array([3.926602, 7.068583, 10.210176, 13.351768])
    analytic = roots**2 * np.sqrt(7.875 / 0.405)
    for frame in ("SFree", "ClSupp"):
        omega = ModalPacket.of_plant(spec_for_frame(paper, frame), 4).omega
        assert omega == pytest.approx(analytic, rel=1e-3), frame


def test_best_first_misses_clsupp_on_four_modes_and_finds_it_on_one(paper):
    """With four modes the clamped-supported beam resembles Supported more than the Cantilever
    on level 1, so best-first (the paper's search) ends on Supported, though ClSupp's own J is 0:
    Fig. 4's tree is not well ordered for that J.  A*, whose bound is admissible, finds it.  With
    the first mode alone (the paper's packets) best-first finds every model from its own response."""
    four = ModalPacket.of_plant(spec_for_frame(paper, "ClSupp"), 4)
    assert identify_model(paper, four, "best-first").model == "Supported"
    assert identify_model(paper, four, "astar").model == "ClSupp"
    for frame in paper.candidates():
        one = ModalPacket.of_plant(spec_for_frame(paper, frame), 1)
        assert identify_model(paper, one, "best-first").model == frame
