"""The report figures' own arithmetic and layout: the moving RMS against its closed form, and
at most eight curves, each with its marker, to a campaign panel."""

from __future__ import annotations

import numpy as np
import pytest

from cmr_kb.campaign.report import LINES_PER_PANEL, write_campaign_report
from cmr_kb.campaign.run import run_campaign
from cmr_kb.campaign.spec import parse_campaign
from cmr_kb.loop.report import moving_rms


def test_the_moving_rms_of_a_sine_over_whole_periods_is_its_amplitude_over_root_two():
    # 100 samples per period: a window of one period holds the mean of sin^2 exactly (1/2),
    # up to the round-off of a cumulative sum of 10^4 terms (1e-12 relative is ample).
    k = np.arange(10_000)
    x = 3.0 * np.sin(2 * np.pi * k / 100 + 0.3)
    rms = moving_rms(x, 100)
    assert rms[99:] == pytest.approx(3.0 / np.sqrt(2), rel=1e-12)
    # Before a whole window has passed, the RMS of what there is.
    assert rms[0] == pytest.approx(abs(x[0]))
    x[500] = np.nan
    assert np.isnan(moving_rms(x, 100)[500])


def test_a_campaign_figure_puts_at_most_eight_curves_on_a_panel(tmp_path, monkeypatch):
    import cmr_kb.plotting as plotting

    text = """\
name = "panels"
study = "identification"
seed = 1
replicates = 1
identify = "model"

[grid]
noise = [0.0, 0.1]
frames = ["ClFree", "ClMass"]
search = ["best-first", "astar"]
modes = [1, 2, 4]
sensors = [[0.4], [0.4, 0.7]]
"""
    path = tmp_path / "c.toml"
    path.write_text(text)
    loaded = parse_campaign(text, path)
    run = run_campaign(loaded, tmp_path / "out", workers=0)
    seen = []
    real = plotting.save_report_png

    def capture(fig, directory, name, written):
        seen.append((name, [ax for ax in fig.axes]))
        real(fig, directory, name, written)

    monkeypatch.setattr(plotting, "save_report_png", capture)
    write_campaign_report(loaded, run.records, tmp_path / "rep")
    axes = dict(seen)["accuracy.png"]
    # 2 searches x 3 modes x 2 sensor sets = 12 curves, every plant pooled: two panels.
    curves = [len(ax.get_legend().get_texts()) for ax in axes]
    assert sum(curves) == 12 and max(curves) <= LINES_PER_PANEL and len(axes) == 2
    for ax in axes:
        markers = {
            line.get_marker() for line in ax.get_lines() if line.get_marker() not in (None, "None", "", "_")
        }  # "_": the caps
        assert len(markers) == len(ax.get_legend().get_texts())
