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
"""

from __future__ import annotations

from importlib.metadata import version
from pathlib import Path

import pytest
from pytest_textual_snapshot import SVGImageExtension
from syrupy import SnapshotAssertion
from syrupy.extensions.base import AbstractSyrupyExtension
from syrupy.location import PyTestLocation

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
    return _TextualVersionAssertion(update_snapshots=snapshot.update_snapshots,
                                    extension_class=snapshot.extension_class,
                                    test_location=snapshot.test_location, session=snapshot.session)


@pytest.mark.parametrize("tab", list(TABS))
def test_tab_at_120x40(tab, snap_compare, snapshot, monkeypatch):
    monkeypatch.chdir(ROOT)
    recorded = Path(TextualVersionSVGExtension.dirname(test_location=snapshot.test_location))
    if not snapshot.update_snapshots:
        assert recorded.is_dir(), (
            f"no pictures recorded for textual {TEXTUAL_VERSION} ({recorded}): record them with "
            f"`python -m pytest {Path(__file__).relative_to(ROOT)} --snapshot-update` and review them")
    assert snap_compare(make_app(), terminal_size=SIZE, run_before=TABS[tab]), (
        f"the {tab} tab differs from its reviewed picture (textual {TEXTUAL_VERSION}): see snapshot_report.html")
