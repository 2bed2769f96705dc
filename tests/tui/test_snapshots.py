"""Pictures of every tab at 120x40 against the reviewed ones (pytest-textual-snapshot).

An SVG picture made with one textual release does not match one made with another
(widgets, styles and the SVG writer change), and CI runs the suite at the newest
textual and at the floor (0.86.2). So the pictures are kept per textual version,
in ``snapshots/textual-<major.minor>/`` beside this file: each run compares with
the set of its own version, and ``--snapshot-update`` at one version neither sees
nor deletes the other's. A textual version with no recorded set fails (the picture
has not been reviewed), it is not skipped. Record and review a set with

    python -m pytest tests/tui/test_snapshots.py --snapshot-update

(at the floor: in a venv made as .ci/run makes its lowest-versions one), then look
at the SVG files before committing them. The states are those of tab_states.py;
tests/tui/test_layout_fit.py checks the same states for cut columns and text
without a picture.

A picture holds on any machine only if the numbers on it are shown to the digits
their computation determines, away from a rounding boundary by more than what
another machine's round-off can move them: the Measure tab's numbers are checked
for that here, and under ``--perturb-ulps`` the tabs that compute are pictured
with their numeric inputs moved by a few ulps (see tests/roundoff.py).
"""

from __future__ import annotations

import asyncio
import dataclasses
from importlib.metadata import version
from pathlib import Path

import pytest
from pytest_textual_snapshot import SVGImageExtension
from syrupy import SnapshotAssertion
from syrupy.extensions.base import AbstractSyrupyExtension
from syrupy.location import PyTestLocation

from cmr_kb_tui import control_view, identify_view, measure_view, rules_view

from .tab_states import ROOT, SIZE, TABS, make_app

#: The textual release the pictures belong to, e.g. "8.2" or "0.86".
TEXTUAL_VERSION = ".".join(version("textual").split(".")[:2])


class TextualVersionSVGExtension(SVGImageExtension):
    """The plugin's SVG pictures, one folder per textual version, beside (not in) ``__snapshots__``.

    Not inside: syrupy's default extension claims every file under ``__snapshots__``,
    and a full run would report the other version's pictures as unused (failing the
    run) or, with ``--snapshot-update``, delete them.
    """

    @classmethod
    def dirname(cls, *, test_location: PyTestLocation) -> str:
        return str(Path(test_location.filepath).parent / "snapshots" / f"textual-{TEXTUAL_VERSION}")


class _TextualVersionAssertion(SnapshotAssertion):
    """``snap_compare`` asks for the plugin's SVG extension; give it the per-version one."""

    def use_extension(self, extension_class: type[AbstractSyrupyExtension] | None = None) -> SnapshotAssertion:
        if extension_class is SVGImageExtension:
            extension_class = TextualVersionSVGExtension
        return super().use_extension(extension_class)


@pytest.fixture
def snapshot(snapshot: SnapshotAssertion) -> SnapshotAssertion:
    # syrupy's own fixture, as the subclass above (the fields are syrupy's public ones).
    return _TextualVersionAssertion(
        update_snapshots=snapshot.update_snapshots,
        extension_class=snapshot.extension_class,
        test_location=snapshot.test_location,
        session=snapshot.session,
    )


def _perturbed_packet(load, perturb):
    def load_perturbed(*args, **kwargs):
        packet = load(*args, **kwargs)
        return dataclasses.replace(
            packet, omega=perturb(packet.omega), shapes=None if packet.shapes is None else perturb(packet.shapes)
        )

    return load_perturbed


def _perturbed_packet_file(read, perturb):
    """``packet_from_file`` whose packet is moved by a few ulps, as :func:`_perturbed_packet`."""

    def read_perturbed(*args, **kwargs):
        loaded = read(*args, **kwargs)
        return loaded._replace(packet=_perturbed_packet(lambda: loaded.packet, perturb)())

    return read_perturbed


def _perturbed_beam(call, perturb, key):
    """``call`` with the frame's EI and rhoA moved by a few ulps (unless given)."""

    def perturbed(kb, *args, **kwargs):
        frame = args[0] if args else kwargs["frame"]
        slots = kb.slot_values(frame)
        given = kwargs.get(key) or {}
        kwargs[key] = {"EI": perturb(float(slots["EI"])), "rhoA": perturb(float(slots["rhoA"])), **given}
        return call(kb, *args, **kwargs)

    return perturbed


def perturb_inputs(tab, perturb, monkeypatch) -> bool:
    """Move the numbers ``tab`` computes from by a few ulps; False for a tab that computes nothing."""
    if tab == "measure":
        monkeypatch.setattr(
            measure_view, "simulate_test", _perturbed_beam(measure_view.simulate_test, perturb, "overrides")
        )
    elif tab == "control":
        monkeypatch.setattr(
            control_view, "design_controller", _perturbed_beam(control_view.design_controller, perturb, "parameters")
        )
    elif tab == "identify":
        monkeypatch.setattr(
            identify_view, "packet_from_file", _perturbed_packet_file(identify_view.packet_from_file, perturb)
        )
    elif tab == "rules":
        monkeypatch.setattr(rules_view, "load_packet", _perturbed_packet(rules_view.load_packet, perturb))
    else:
        return False
    return True


@pytest.mark.parametrize("tab", list(TABS))
def test_tab_at_120x40(tab, snap_compare, snapshot, monkeypatch, perturb):
    monkeypatch.chdir(ROOT)
    if perturb and not perturb_inputs(tab, perturb, monkeypatch):
        pytest.skip(f"the {tab} tab shows no number computed at this state")
    recorded = Path(TextualVersionSVGExtension.dirname(test_location=snapshot.test_location))
    if not snapshot.update_snapshots:
        assert recorded.is_dir(), (
            f"no pictures recorded for textual {TEXTUAL_VERSION} ({recorded}): record them with "
            f"`python -m pytest {Path(__file__).relative_to(ROOT)} --snapshot-update` and review them"
        )
    assert snap_compare(make_app(), terminal_size=SIZE, run_before=TABS[tab]), (
        f"the {tab} tab differs from its reviewed picture (textual {TEXTUAL_VERSION}): see snapshot_report.html"
    )


#: How far, relative, round-off can move what the Measure tab shows: the fit window of each
#: mode is bounded by half-power lines, so a plant moved by a few ulps, or another BLAS, can
#: move a line in or out of it.  Over 24 plants with EI and rhoA moved by up to 8 ulps the
#: frequencies moved by up to 1.6e-6, the damping ratios and the MAC to neighbours by up to
#: 7.6e-4, the MPC by 5e-6 and the coherence by 1.6e-9; twice that here.
MEASURE_PRECISION = {"frequency": 3e-6, "damping": 1.5e-3, "mpc": 1e-5, "coherence": 1e-8, "mac": 1.5e-3}


def test_the_measure_tab_shows_numbers_away_from_their_rounding_boundaries(monkeypatch):
    """Every number of the pictured Measure tab renders the same anywhere within its precision,
    so the picture does not depend on the machine's round-off."""
    monkeypatch.chdir(ROOT)

    async def extraction():
        app = make_app()
        async with app.run_test(size=SIZE) as pilot:
            await TABS["measure"](pilot)
            return app.query_one(measure_view.MeasurePane).extraction

    found = asyncio.run(extraction())
    assert found is not None and len(found.modes) >= 4
    formats = {
        "frequency": measure_view.FREQUENCY_FORMAT,
        "damping": measure_view.DAMPING_FORMAT,
        "mpc": measure_view.QUALITY_FORMAT,
        "coherence": measure_view.QUALITY_FORMAT,
        "mac": measure_view.QUALITY_FORMAT,
    }
    too_close = []
    for i, (mode, mac) in enumerate(zip(found.modes, found.neighbour_mac), start=1):
        values = {
            "frequency": mode.frequency_hz,
            "damping": mode.damping,
            "mpc": mode.mpc,
            "coherence": mode.coherence,
            "mac": mac,
        }
        for name, value in values.items():
            p, fmt = MEASURE_PRECISION[name], formats[name]
            shown = {format(value * (1 + k * p), fmt) for k in (-1, 0, 1)}
            if len(shown) > 1:
                too_close.append(f"mode {i} {name} {value!r}: {sorted(shown)}")
    assert not too_close, "numbers within their precision of a rounding boundary:\n" + "\n".join(too_close)
