"""Modal data: the packet of measured modes and the record of the plant it was measured on.

The data types that measurement produces and identification, the monitor and the
loop consume, below all of them: reading a packet does not need the measurement
path (FRF estimation, modal extraction), and identification imports no part of it.
Packet files (TOML, JSON, UFF) are read and written by :mod:`cmr_kb.measure.packet`.
"""

from cmr_kb.modal.packet import SCALINGS, ModalPacket, packet_from_mapping
from cmr_kb.modal.plant_record import RECORDED_SLOTS, PlantRecord

__all__ = ["ModalPacket", "PlantRecord", "RECORDED_SLOTS", "SCALINGS", "packet_from_mapping"]
