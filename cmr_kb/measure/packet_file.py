"""A modal packet from any input file: a packet itself, or a measurement to extract one from.

The one place that tells the inputs apart by what they hold: ``cmr-kb identify`` and the
TUI's Identify tab both read their input through :func:`packet_from_file`.

* ``.toml``, ``.json``: a packet file (:func:`~cmr_kb.measure.packet.load_packet`);
* ``.npz``, ``.csv``: time data or FRFs (:func:`~cmr_kb.measure.files.read_measurement`),
  whose modes are extracted by :func:`~cmr_kb.measure.pipeline.modal_analysis`;
* ``.uff``, ``.unv``: read once, and a packet (dataset 55) or a measurement (dataset 58)
  after what the file holds.

Any other suffix is refused as :func:`load_packet` refuses it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

from cmr_kb.measure.mode_count import mode_count_warning
from cmr_kb.modal import ModalPacket

if TYPE_CHECKING:
    from cmr_kb.measure.files import Measurement

__all__ = ["PacketFile", "packet_from_file"]


class PacketFile(NamedTuple):
    """What :func:`packet_from_file` read.

    Attributes
    ----------
    packet : ModalPacket
        The packet, as read or as extracted from the measurement.
    warnings : list of str
        What the user should know before trusting it: fewer modes than J compares, and for
        a measurement the extraction's warnings (sample rate, resolution, window).
    measured : bool
        True when the packet was extracted from time data or FRFs here.
    """

    packet: ModalPacket
    warnings: list[str]
    measured: bool


def packet_from_file(path: str | Path, n_modes: int | None = None) -> PacketFile:
    """The modal packet in, or extracted from, the file at ``path``.

    Parameters
    ----------
    path : str or Path
        A packet file (``.toml``, ``.json``, UFF dataset 55) or a measurement: time data
        (``.npz``, ``.csv``, UFF dataset 58) or FRFs (``.npz``, UFF dataset 58).
    n_modes : int, optional
        The modes J compares (the knowledge file's ``modes``): a measurement's packet
        keeps that many, and a packet with fewer gets a warning. None: every mode found,
        and no count warning.

    Returns
    -------
    PacketFile
        The packet, its warnings and whether it was extracted here.

    Raises
    ------
    PacketError, InputFormatError
        An unreadable or malformed file, or an unknown suffix; the message names the file.
    ModelError
        A measurement in which no mode is found.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".npz", ".csv"):
        from cmr_kb.measure.files import read_measurement

        return _extracted(read_measurement(path), path, n_modes)
    if suffix in (".uff", ".unv"):
        # Imported here: UFF reading pulls FRF estimation (scipy.signal), which packet files do not need.
        from cmr_kb.measure.files import check_measurement_values
        from cmr_kb.measure.uff import read_uff

        found = read_uff(path)
        if not isinstance(found, ModalPacket):
            return _extracted(check_measurement_values(found, path), path, n_modes)
        packet = found
    else:
        from cmr_kb.measure.packet import load_packet

        packet = load_packet(path)
    warning = None if n_modes is None else mode_count_warning(len(packet.omega), n_modes)
    return PacketFile(packet, [warning] if warning else [], False)


def _extracted(data: Measurement, path: Path, n_modes: int | None) -> PacketFile:
    """The packet of the modes :func:`modal_analysis` finds in a measurement, with its warnings."""
    from cmr_kb.measure.pipeline import modal_analysis

    _, extraction = modal_analysis(data, n_modes=n_modes)
    packet = extraction.packet(n_modes, source=str(path))
    # The extraction's warnings include too few modes for J among them.
    return PacketFile(packet, list(extraction.warnings), True)
