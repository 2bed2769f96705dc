"""The recovery check that authors run with `cmr-kb kb order`."""

from cmr_kb.identify import check_ordering
from cmr_kb.kb import parse_knowledge


def test_best_first_recovers_every_shipped_model_and_epsilon_obeys_eq_26(beams_kb):
    report = check_ordering(beams_kb)
    assert report.recovers_every_model
    assert all(r.found == r.model for r in report.rows)
    assert report.epsilon_ok  # epsilon <= least separation / 2
    assert min(r.margin for r in report.rows) > 4.0


def test_best_first_misses_clsupp_in_a_tree_ordered_by_root_then_tip(beams_text):
    # The paper's alternative order (root condition, then tip condition, then payload)
    # puts clamped-supported under the cantilever; its response is closer to the
    # pinned-root family, so best-first goes down the wrong branch.
    text = beams_text.replace(
        'characteristics = [["left", "right"], "tip_mass"]', 'characteristics = ["left", "right", "tip_mass"]'
    )
    text = text.replace('[frames.ClSupp]\nis_a = "Beam"', '[frames.ClSupp]\nis_a = "ClFree"')
    text = text.replace('[frames.ClSprg]\nis_a = "Beam"', '[frames.ClSprg]\nis_a = "ClFree"')
    text = text.replace('[frames.Supported]\nis_a = "Beam"', '[frames.Supported]\nis_a = "PinFree"')
    text = text.replace('[frames.SprgSupp]\nis_a = "Beam"', '[frames.SprgSupp]\nis_a = "SprgFree"')
    kb = parse_knowledge(text)
    report = check_ordering(kb)
    assert not report.recovers_every_model
    failed = {r.model for r in report.rows if not r.ok}
    assert "ClSupp" in failed
