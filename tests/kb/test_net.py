"""The discrimination net and model propagation."""

import networkx as nx
import pytest

from cmr_kb.identify import regular_space
from cmr_kb.kb import DiscriminationNet, parse_knowledge
from tests.conftest import MINIMAL_KNOWLEDGE


def test_beams_net_is_an_arborescence_rooted_at_beam(beams_net):
    assert nx.is_arborescence(beams_net.frame_graph)
    assert beams_net.root == "Beam"
    assert beams_net.models_in_space == 12


def test_model_propagation_each_model_is_its_own_child(beams_net):
    first = beams_net.first_level()
    assert ("ClFree", 1) in first and ("ClSupp", 1) in first and len(first) == 7
    children = beams_net.expand(("ClFree", 1))
    assert children[0] == ("ClFree", 2)
    assert {c[0] for c in children} == {"ClFree", "ClMass", "ClMassLg"}
    assert beams_net.expand(("ClFree", 2)) == []  # the bottom
    assert beams_net.expand(("ClSupp", 1)) == []  # a leaf on level 1


@pytest.mark.parametrize("n,k", [(2, 3), (3, 2), (4, 3)])
def test_regular_tree_has_n_to_the_k_models_at_the_bottom(n, k):
    # Fig. 2: with model propagation a regular tree of branching n and depth k holds N = n^k models.
    net = regular_space(n, k).net
    assert net.models_in_space == n**k
    bottom = [node for node in net.search_graph if node[1] == k]
    assert len(bottom) == n**k
    assert all(len(net.expand(node)) == n for node in net.search_graph if 0 < node[1] < k)


def test_irregular_tree_levels_can_be_skipped():
    parents = {"R": None, "A": "R", "B": "R", "A3": "A", "A2": "A"}
    levels = {"R": 0, "A": 1, "B": 1, "A2": 2, "A3": 3}
    net = DiscriminationNet(parents, levels)
    assert net.expand(("A", 1)) == [("A", 2), ("A2", 2)]
    assert net.expand(("A", 2)) == [("A", 3), ("A3", 3)]
    assert net.expand(("B", 1)) == []
    assert net.descendants_below(("A", 1)) == {"A2", "A3"}


def test_levels_must_descend():
    with pytest.raises(ValueError, match="not below its parent"):
        DiscriminationNet({"R": None, "A": "R", "B": "A"}, {"R": 0, "A": 1, "B": 1})


def test_summary_rows_match_knowledge(beams_net, beams_kb):
    rows = {r.name: r for r in beams_net.summary()}
    assert rows["Beam"].level == 0 and not rows["Beam"].candidate
    assert rows["ClMass"].level == 2 and rows["ClMass"].level_of_abstraction == 0
    assert rows["ClSupp"].level == 1 and rows["ClSupp"].level_of_abstraction == 1
    data = beams_net.to_dict()
    # The models of knowledge/beams.toml, read off the file: the four level-1 leaves
    # (ClSupp, ClSprg, Supported, SprgSupp) and, at level 2, the three families that
    # branch (ClFree: itself, ClMass, ClMassLg; PinFree: itself, SMass, SMassLg;
    # SprgFree: itself, SprgMass) = 4 + 3 + 3 + 2 = 12.
    assert data["models_in_space"] == 12 and data["levels"] == 2
    # Eqs. (6)-(7) counted by hand from the file.  Stored once (with inheritance):
    # Beam 8 (length, EI, rhoA, elements, damping_ratio, sensors_x, actuators_x,
    # excitation_x), ClFree 1, PinFree 1, SprgFree 3, ClSupp 2, ClSprg 3, Supported 2,
    # SprgSupp 4, and tip_mass in each of the five loaded frames: 29.  Stored in every
    # frame (without): Beam 8, ClFree 9, PinFree 9, SprgFree 11, ClSupp 10, ClSprg 11,
    # Supported 10, SprgSupp 12, ClMass/ClMassLg/SMass/SMassLg 10 each, SprgMass 12: 132.
    assert data["inheritance"]["values_with_inheritance"] == 29
    assert data["inheritance"]["values_without_inheritance"] == 132


def test_inheritance_counts_of_a_three_level_chain():
    # Root sets 5 slots, Clamped adds `left`, Loaded adds `tip_mass` (tests/conftest.py).
    # With inheritance each value is stored once: 5 + 1 + 1 = 7; without, every frame
    # stores all it has: 5 + 6 + 7 = 18, so inheritance saves 11 of 18 values.
    count = parse_knowledge(MINIMAL_KNOWLEDGE).inheritance_count()
    assert (count.with_inheritance, count.without_inheritance) == (7, 18)
    assert count.saved_fraction == pytest.approx(11 / 18)
    net = DiscriminationNet.from_knowledge(parse_knowledge(MINIMAL_KNOWLEDGE))
    # A chain Root -> Clamped -> Loaded: Clamped on level 1, Loaded below it, so the
    # models are Clamped (carried down) and Loaded at the bottom.
    assert net.ancestors("Loaded") == ["Clamped", "Root"] and net.models_in_space == 2
