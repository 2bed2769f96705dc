"""The Monitor's identify hook: the loop's way for EST and the identification cycle to plug in."""

import numpy as np

from cmr_kb.identify import identify_model
from cmr_kb.modal import ModalPacket
from cmr_kb.rules import Monitor
from cmr_kb.structures import modal_response, spec_for_frame


def test_the_hook_replaces_identify_model(beams_kb):
    spec = spec_for_frame(beams_kb, "ClMass")
    r = modal_response(spec, 4)
    packet = ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x)
    calls = []

    def identify(kb, pkt, search, parameters=None, net=None):
        calls.append((search, dict(parameters or {})))
        return identify_model(kb, pkt, search, parameters=parameters, net=net)

    monitor = Monitor(beams_kb, "ClFree", design_options={"sensing": "disp-vel", "pairs": 1}, identify=identify)
    for k in range(3):
        monitor.process(packet, t=float(k))
    assert calls == [("best-first", {})]
    assert monitor.identifications == 1 and monitor.controller.model == "ClMass"
    # Without the hook the monitor uses identify_model itself.
    assert Monitor(beams_kb, "ClFree").identify is identify_model
    assert np.isfinite(monitor.log.events[0]["h"])
