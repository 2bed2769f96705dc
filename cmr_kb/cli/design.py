"""`design`: the optimal output-feedback gain for a model, judged on the actual plant."""

from __future__ import annotations

import argparse
from pathlib import Path

from cmr_kb.cli.common import Commands, OptionError, kb_option, load_kb, option, print_json, whole_between, write_json
from cmr_kb.inputs import check_output_path
from cmr_kb.kb.schema import MAX_ELEMENTS

__all__ = ["add_parsers"]


def add_parsers(sub: Commands) -> None:
    """`design`: the output-feedback gain."""
    design = sub.add("design", help="design an optimal output-feedback gain and judge it on the plant")
    kb_option(design)
    design.add_argument("model", help="frame name, or an identified-model JSON file (e.g. identify --json output)")
    design.add_argument(
        "--sensing",
        choices=("moment-rate", "disp-vel"),
        default="moment-rate",
        help="moment actuators with moment-rate sensors, or forces with displacement and "
        "velocity sensors (default moment-rate)",
    )
    design.add_argument(
        "--pairs",
        type=int,
        default=None,
        metavar="N",
        help="collocated sensor-actuator pairs (1: SISO; default: all actuators_x)",
    )
    design.add_argument("--q", choices=("energy", "inverse-eig"), default="energy", help="state weight Q")
    design.add_argument(
        "--r",
        type=option("--r", _control_weight),
        default="auto",
        metavar="VALUE",
        help="control weight, R = VALUE I; 'auto' (default): the largest r whose closed loop damps "
        "the first mode to 0.05 (see docs/guides/control.md)",
    )
    design.add_argument(
        "--rate-hz",
        type=option("--rate-hz", _rate),
        default="500",
        metavar="HZ",
        help="the controller's sample rate: a sampled-data design at HZ, judged on all modes of "
        "the model's mesh with its gain and delay margins; 'continuous' for the continuous "
        "design (default 500, as a scenario's controller)",
    )
    design.add_argument(
        "--delay",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="one sample of computation delay, u[k] = -G y[k-1] (default on)",
    )
    design.add_argument(
        "--rolloff",
        type=option("--rolloff", _rolloff),
        default=argparse.SUPPRESS,
        metavar="FACTOR|none",
        help="sampled designs: a first-order low-pass on every output with its corner at FACTOR "
        "times the model's first elastic frequency, the gain designed on the filtered "
        "outputs (default 3); 'none' for the outputs themselves",
    )
    design.add_argument(
        "--damping-ratio", type=float, default=None, metavar="Z", help="modal damping ratio (default: the model's)"
    )
    # The old spelling, kept working (one name per quantity: damping_ratio).
    design.add_argument("--zeta", dest="damping_ratio", type=float, default=None, help=argparse.SUPPRESS)
    design.add_argument(
        "--modes",
        type=whole_between(1, None, "--modes must be at least 1"),
        default=None,
        metavar="N",
        help="elastic modes in the design model",
    )
    design.add_argument(
        "--plant",
        default=None,
        metavar="FRAME",
        help="actual plant frame, the truth the gain is judged on (default: the model's frame, "
        "without identified parameters)",
    )
    design.add_argument(
        "--plant-set",
        action="append",
        type=option("--plant-set", _override),
        default=[],
        metavar="SLOT=VALUE",
        dest="plant_set",
        help="override a numeric slot of the actual plant (repeatable), e.g. --plant-set EI=8.27",
    )
    design.add_argument(
        "--plant-elements",
        type=whole_between(1, MAX_ELEMENTS, f"--plant-elements must be between 1 and {MAX_ELEMENTS}"),
        default=None,
        metavar="N",
        help=f"elements of the plant mesh, at most {MAX_ELEMENTS} (default 4x the model's)",
    )
    design.add_argument("--json", action="store_true", help="print JSON")
    design.add_argument(
        "--plot", type=Path, default=None, metavar="OUT.png", help="plot the impulse response (needs matplotlib)"
    )
    design.add_argument(
        "--export", type=Path, default=None, metavar="OUT.json", help="write design model and closed loops as arrays"
    )
    design.set_defaults(func=_cmd_design)


def _control_weight(text: str) -> float | str:
    """``--r``: "auto", or a control weight :func:`~cmr_kb.control.design.check_control_weight` takes."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise OptionError(f"--r {text!r}: expected a positive number or 'auto'") from None
    from cmr_kb.control.design import check_control_weight

    checked = check_control_weight(value)
    assert checked is not None  # a number is never "auto"
    return checked


def _rate(text: str) -> float | None:
    """``--rate-hz``: a number of Hz, or None for "continuous"."""
    from cmr_kb.control import rate_from_text

    return rate_from_text(text)


def _rolloff(text: str) -> float | None:
    """``--rolloff``: a factor, or None for "none"."""
    from cmr_kb.control import rolloff_from_text

    return rolloff_from_text(text)


def _override(text: str) -> tuple[str, float]:
    """``--plant-set SLOT=VALUE``: a checked slot override."""
    from cmr_kb.measure.plant import parse_overrides

    ((slot, value),) = parse_overrides([text]).items()
    return slot, value


def _cmd_design(args: argparse.Namespace) -> int:
    from cmr_kb.control import ROLLOFF_FACTOR, design_controller
    from cmr_kb.control.design_text import design_text
    from cmr_kb.identify import load_identified

    for output, what in ((args.plot, "plot"), (args.export, "export")):
        if output is not None:
            check_output_path(output, what)
    kb = load_kb(args)
    if args.model.endswith(".json"):
        identified = load_identified(args.model, kb)
        model, parameters = identified.model, identified.parameters
    else:
        kb.frame(args.model)
        model, parameters = args.model, {}
    if args.plant is not None:
        kb.frame(args.plant)
    report = design_controller(
        kb,
        model,
        sensing=args.sensing,
        pairs=args.pairs,
        q=args.q,
        r=args.r,
        damping_ratio=args.damping_ratio,
        parameters=parameters,
        n_modes=args.modes,
        plant_frame=args.plant,
        plant_parameters=dict(args.plant_set),
        plant_elements=args.plant_elements,
        rate_hz=args.rate_hz,
        delay=args.delay,
        # Not given: the default factor; `--rolloff none`: None, no filter.
        rolloff=getattr(args, "rolloff", ROLLOFF_FACTOR),
    )
    if args.plot is not None:
        from cmr_kb.control.plot import plot_response

        plot_response(report, args.plot)
    if args.export is not None:
        write_json(
            args.export,
            {
                "design_model": report.design.to_dict(),
                "G": report.G.tolist(),
                "closed_loop_design": report.closed_loop("design"),
                "closed_loop_plant": report.closed_loop("plant"),
            },
        )
    data = report.to_dict()
    if args.json:
        print_json(data)
        return 0
    print(design_text(report))
    return 0
