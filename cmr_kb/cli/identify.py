"""`identify`: the model search, the identification cycle and EST, on a packet or a measurement."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from cmr_kb.cli.common import Commands, kb_option, load_kb, option, print_json, warn
from cmr_kb.errors import CmrKbError
from cmr_kb.inputs import check_output_path

if TYPE_CHECKING:
    from cmr_kb.kb import KnowledgeBase
    from cmr_kb.modal import ModalPacket

__all__ = ["add_parsers"]


def add_parsers(sub: Commands) -> None:
    """`identify`: the model search, the identification cycle, EST."""
    ident = sub.add("identify", help="find the model that best matches a modal packet or a measurement")
    kb_option(ident)
    ident.add_argument(
        "packet",
        type=Path,
        help="modal packet (.toml, .json, .uff dataset 55), time data (.npz, .csv, .uff dataset "
        "58) or FRFs (.npz, .uff dataset 58)",
    )
    ident.add_argument(
        "--search", choices=("best-first", "astar", "exhaustive"), default="best-first", help="how the net is searched"
    )
    ident.add_argument(
        "--astar-fallback",
        action="store_true",
        help="when best-first finds no model within epsilon, continue with A* before declaring the "
        "data outside the model space (the result says so)",
    )
    ident.add_argument(
        "--params",
        action="store_true",
        help="the identification cycle (Corollary 3): model and parameter identification in turn",
    )
    ident.add_argument(
        "--est",
        nargs="?",
        const="",
        default=None,
        metavar="FORM",
        help="EST instead: parameter identification only, on the a priori form "
        "(default the knowledge file's first model)",
    )
    ident.add_argument(
        "--prior",
        action="append",
        type=option("--prior", _assignment),
        default=[],
        metavar="SLOT=VALUE",
        help="a priori slot value in the slot's unit, replacing the knowledge file's (repeatable)",
    )
    ident.add_argument(
        "--mck",
        type=Path,
        metavar="OUT.npz",
        help="write the identified model's symmetric M, C, K at NM sensor DOFs (MCKID)",
    )
    ident.add_argument(
        "--mass-normalized",
        action="store_true",
        help="the packet's shapes have unit modal mass (detected for measurements with a driving-point sensor)",
    )
    ident.add_argument("--json", action="store_true", help="print JSON")
    ident.set_defaults(func=_cmd_identify)


def _assignment(text: str) -> tuple[str, float]:
    """``--prior SLOT=VALUE`` as a pair; the value is checked by the parameter identification."""
    from cmr_kb.measure.plant import parse_assignments

    ((slot, value),) = parse_assignments([text]).items()
    return slot, value


def _cmd_identify(args: argparse.Namespace) -> int:
    from cmr_kb.identify import identify_model
    from cmr_kb.measure import packet_from_file

    kb = load_kb(args)
    parametric = args.params or args.est is not None
    if not parametric and (args.prior or args.mck is not None or args.mass_normalized):
        raise CmrKbError("--prior, --mck and --mass-normalized go with --params or --est")
    if args.astar_fallback and (args.search != "best-first" or args.est is not None):
        raise CmrKbError("--astar-fallback continues a best-first search: it goes with --search best-first, not --est")
    if args.params and args.est is not None:
        raise CmrKbError("--params runs the identification cycle and --est the EST baseline: choose one")
    packet, warnings, _ = packet_from_file(args.packet, kb.header.modes)
    if parametric:
        warn(warnings)
        return _identify_parameters(args, kb, packet)
    result = identify_model(kb, packet, args.search, astar_fallback=args.astar_fallback)
    if args.json:
        print_json({**result.to_dict(), "warnings": warnings})
        return 0
    warn(warnings)
    print(result.text(kb.header.modes))
    return 0


def _identify_parameters(args: argparse.Namespace, kb: KnowledgeBase, packet: ModalPacket) -> int:
    """``identify --params`` (the cycle) or ``identify --est`` (EST), printed or as JSON."""
    from cmr_kb.identify import estimate_est, identify_cycle, reduced_model, write_reduced_model

    if args.mck is not None and args.mck.suffix.lower() != ".npz":
        raise CmrKbError(f"--mck {args.mck}: the MCK model is written as .npz")
    if args.mck is not None:
        check_output_path(args.mck, "MCK model")
    prior = dict(args.prior)
    # Without --mass-normalized the library takes the packet's own record of its scaling
    # (unit modal mass when the extraction had a measured force and a driving-point sensor).
    mass_normalized = True if args.mass_normalized else None
    if args.est is not None:
        fit = estimate_est(kb, packet, args.est or None, prior=prior, mass_normalized=mass_normalized)
        data = {**fit.to_dict(), "method": "EST", "match": fit.J <= kb.header.epsilon}
        text = fit.text(kb.header.epsilon, "EST on the a priori form")
    else:
        result = identify_cycle(
            kb,
            packet,
            search=args.search,
            prior=prior,
            mass_normalized=mass_normalized,
            astar_fallback=args.astar_fallback,
        )
        fit = result.fit
        data = {**result.to_dict(), "method": "CMR"}
        text = result.text()
    if packet.plant is not None:
        from cmr_kb.identify import plant_parameter_errors

        # The measurement was simulated: the identified values against the plant's true ones.
        data["param_errors_pct"] = plant_parameter_errors({s: fit.parameters[s] for s in fit.free}, packet.plant, kb)
    if args.mck is not None:
        mck = reduced_model(
            kb,
            fit.frame,
            fit.parameters,
            sensors_x=packet.sensors_x,
            damping=None if packet.damping is None else packet.damping[: kb.header.modes],
        )
        write_reduced_model(mck, args.mck)
        data["mck"] = {"output": str(args.mck), **mck.to_dict()}
    if args.json:
        print_json(data)
        return 0
    print(text)
    if packet.plant is not None and data.get("param_errors_pct"):  # the errors come only with a plant
        overrides = ", ".join(f"{k}={v:g}" for k, v in packet.plant.overrides.items())
        print(
            f"errors against the simulated plant ({packet.plant.frame}{', ' + overrides if overrides else ''}): "
            + ", ".join(f"{k} {v:+.3g}%" for k, v in data["param_errors_pct"].items())
        )
    if args.mck is not None:
        print(
            f"wrote {args.mck}: M, C, K of order {len(data['mck']['dofs_x'])} at x = "
            f"{', '.join(f'{x:g}' for x in data['mck']['dofs_x'])} m"
        )
    return 0
