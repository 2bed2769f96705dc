"""A reduced form of issue 8's accuracy study, through the measurement path.

Plants of the shipped families (4x finer mesh, at the knowledge file's values:
the independent truth) are tested by simulation with 10% sensor noise, their
FRFs estimated and modes extracted; the cycle starts from EI and rhoA scales
drawn within +-30% (fixed seeds).  The sample rate is simulate's default,
2.56x the fourth elastic frequency: with the force simulated as the
band-limited signal its samples describe, the FRFs carry no hold bias (under
the zero-order hold of the force, EI and rhoA came out 6-10% high here; see
the accuracy table of docs/guides/identify.md).  Measured at these seeds: EI +0.39%, rhoA
+0.36%, tip mass +0.65% (ClMass); EI +0.49%, left_k +0.96%, left_kr -0.89%
(SprgFree).
"""

from cmr_kb.campaign.accuracy import accuracy_study, summarize_accuracy
from cmr_kb.kb import default_knowledge_path, load_knowledge


def test_reduced_accuracy_study():
    kb = load_knowledge(default_knowledge_path())
    trials = accuracy_study(kb, ["ClMass", "SprgFree"], trials=1, noise=0.10, seed=11)
    summary = summarize_accuracy(trials)
    assert summary["true_form"] == 1.0, summary["wrong_forms"]
    assert summary["ratio_within_2pct"] == 1.0
    assert summary["EI_rhoA_within_3pct"] == 1.0, summary["worst_error_pct"]
    assert summary["local_within_10pct"] == 1.0, summary["worst_error_pct"]
    assert all(t.mass_normalized for t in trials)
