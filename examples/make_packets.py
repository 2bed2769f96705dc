"""Write the example packets: a model's own response with multiplicative noise.

    python examples/make_packets.py

The noise is uniform in [-level, +level] on each frequency and each shape
value, seeded, as in the paper's Sec. VI ("corrupted with 10% noise").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cmr_kb.kb import default_knowledge_path, load_knowledge
from cmr_kb.measure import write_packet
from cmr_kb.modal import ModalPacket
from cmr_kb.structures import modal_response, spec_for_frame

HERE = Path(__file__).parent


def noisy_packet(frame: str, level: float, seed: int) -> ModalPacket:
    kb = load_knowledge(default_knowledge_path())
    spec = spec_for_frame(kb, frame)
    r = modal_response(spec, kb.header.modes)
    exact = ModalPacket.from_response(
        r.omega,
        r.shapes,
        spec.sensors_x,
        np.full(len(r.omega), spec.damping_ratio),
        source=f"{frame} response with {level:.0%} uniform noise, seed {seed}",
    )
    return exact.with_noise(level, np.random.default_rng(seed))


if __name__ == "__main__":
    for frame, name in (("ClMass", "clmass_packet.toml"), ("Supported", "supported_packet.json")):
        write_packet(noisy_packet(frame, 0.10, seed=1), HERE / name)
        print(f"wrote {HERE / name}")
