"""Measured data: modal packets (plant simulation and FRF estimation come later)."""

from cmr_kb.measure.packet import ModalPacket, load_packet, packet_from_mapping, write_packet

__all__ = ["ModalPacket", "load_packet", "packet_from_mapping", "write_packet"]
