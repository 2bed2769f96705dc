"""`simulate`, `frf` and `modal`: a simulated modal test, FRF estimation, modal extraction."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cmr_kb.cli.common import Commands, kb_option, load_kb, positive_number, print_json, progress, whole_number
from cmr_kb.errors import CmrKbError
from cmr_kb.inputs import check_output_path
from cmr_kb.kb.schema import MAX_ELEMENTS

__all__ = ["add_parsers"]

#: A seed for numpy's SeedSequence; samples per Welch segment.
_seed = whole_number(0, 2**63 - 1, "between 0 and 2^63 - 1")
_segment_length = whole_number(8, None, "at least 8 samples")


def add_parsers(sub: Commands) -> None:
    """The measurement commands: `simulate`, `frf`, `modal`."""
    sim = sub.add("simulate", help="simulate a modal test of a plant made from a frame")
    kb_option(sim)
    sim.add_argument("frame", help="frame the plant is made from, or a plant TOML file")
    sim.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SLOT=VALUE",
        help="override a slot of the plant (repeatable), e.g. --set EI=8.27 or --set 'supports=[0.6]'",
    )
    sim.add_argument(
        "--elements",
        type=whole_number(1, MAX_ELEMENTS, f"between 1 and {MAX_ELEMENTS} (a knowledge file's limit)"),
        default=None,
        help=f"plant mesh, at most {MAX_ELEMENTS} (default 4x the frame's)",
    )
    sim.add_argument("--damping-ratio", type=float, default=None, metavar="Z", help="modal damping ratio of the plant")
    # The old spelling, kept working (one name per quantity: damping_ratio).
    sim.add_argument("--damping", dest="damping_ratio", type=float, default=None, help=argparse.SUPPRESS)
    sim.add_argument(
        "--excitation", choices=("impulse", "random", "burst", "sweep"), default="random", help="the force signal"
    )
    sim.add_argument("--duration", type=positive_number, default=None, metavar="S", help="record length [s]")
    sim.add_argument("--fs", type=positive_number, default=None, metavar="HZ", help="sample rate [Hz]")
    sim.add_argument("--noise", type=float, default=0.0, metavar="LEVEL", help="sensor noise, fraction of RMS")
    sim.add_argument(
        "--input-noise",
        type=float,
        default=0.0,
        metavar="LEVEL",
        help="noise on the measured force, fraction of its RMS",
    )
    sim.add_argument(
        "--sensor",
        choices=("acceleration", "velocity", "displacement"),
        default="acceleration",
        help="what the sensors measure",
    )
    sim.add_argument("--seed", type=_seed, default=0, help="seed of the random force and the noise")
    sim.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="OUT.npz|.csv|.uff",
        help="time data: NPZ, CSV (one column per channel) or UFF dataset 58",
    )
    sim.add_argument("--json", action="store_true", help="print the summary as JSON")

    frf = sub.add("frf", help="estimate FRFs from time data")
    frf.add_argument("data", type=Path, help="time data, .npz, .csv or .uff")
    frf.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="OUT.npz|.uff",
        help="FRFs: NPZ or UFF dataset 58 (CSV holds time data only)",
    )
    frf.add_argument(
        "--estimator", choices=("H1", "H2"), default="H1", help="H1 (noise on the outputs) or H2 (noise on the force)"
    )
    frf.add_argument("--nperseg", type=_segment_length, default=None, help="samples per Welch segment")
    frf.add_argument("--json", action="store_true", help="print the summary as JSON")

    modal = sub.add("modal", help="extract modes from time data or FRFs into a modal packet")
    modal.add_argument("data", type=Path, help="time data (.npz, .csv or .uff) or FRFs (.npz or .uff)")
    modal.add_argument("-o", "--output", type=Path, required=True, metavar="PACKET.toml|.json|.uff")
    modal.add_argument("--modes", type=int, default=None, metavar="N", help="modes to keep (default all found)")
    modal.add_argument("--fmax", type=float, default=None, metavar="HZ", help="upper end of the band")
    modal.add_argument(
        "--plot",
        type=Path,
        default=None,
        metavar="OUT.png",
        help="plot the FRF with the modes (and the stabilization diagram of lscf, era and ssi); needs matplotlib",
    )
    modal.add_argument(
        "--method",
        choices=("circle", "lscf", "era", "ssi"),
        default="circle",
        help="peak picking with a local least-squares (circle) fit, LSCF with a stabilization "
        "diagram, or on time data ERA (OKID Markov parameters from the measured force) or "
        "covariance-driven SSI (responses only), each with a stabilization diagram "
        "(default circle)",
    )
    modal.add_argument("--json", action="store_true", help="print the summary as JSON")
    sim.set_defaults(func=_cmd_simulate)
    frf.set_defaults(func=_cmd_frf)
    modal.set_defaults(func=_cmd_modal)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from cmr_kb.measure import simulate_test, write_measurement
    from cmr_kb.measure.plant import parse_overrides

    check_output_path(args.output, "measurement", (".npz", ".csv", ".uff", ".unv"))
    kb = load_kb(args)
    plant = None
    if args.frame.endswith(".toml"):
        from cmr_kb.measure import load_plant

        plant = load_plant(args.frame, kb)
    else:
        kb.frame(args.frame)
    try:
        overrides = parse_overrides(args.overrides)
    except CmrKbError as exc:
        raise CmrKbError(f"--set: {exc}") from None
    damping_ratio = args.damping_ratio
    if args.noise < 0 or args.input_noise < 0 or (damping_ratio is not None and not 0 <= damping_ratio < 1):
        raise CmrKbError("--noise and --input-noise must be >= 0 and --damping-ratio in [0, 1)")
    if plant is not None and (overrides or args.elements or damping_ratio is not None):
        raise CmrKbError("--set, --elements and --damping-ratio go into the plant file, not beside it")
    data = simulate_test(
        kb,
        plant or args.frame,
        overrides,
        args.elements,
        damping_ratio,
        args.excitation,
        args.duration,
        args.fs,
        args.noise,
        args.seed,
        args.sensor,
        args.input_noise,
        progress=progress("simulating mode") if sys.stderr.isatty() else None,
    )
    if sys.stderr.isatty():
        print(file=sys.stderr)
    write_measurement(data, args.output)
    summary = {
        "output": str(args.output),
        "fs": data.fs,
        "samples": len(data.force),
        "duration_s": len(data.force) / data.fs,
        "sensors_x": list(data.sensors_x),
        "sensor_kind": data.sensor_kind,
        "excitation_x": data.excitation_x,
        "warnings": list(data.warnings),
    }
    if args.json:
        print_json(summary)
    else:
        for warning in data.warnings:
            print(f"warning: {warning}", file=sys.stderr)
        from cmr_kb.structures.instruments import MomentPair

        actuator = plant.actuator if plant is not None else None
        where = (
            f"a moment pair between x = {actuator.x1:g} and {actuator.x2:g} m"
            if isinstance(actuator, MomentPair)
            else f"a point force at x = {data.excitation_x:g} m"
        )
        print(
            f"wrote {args.output}: {summary['samples']} samples at {data.fs:g} Hz ({summary['duration_s']:.1f} s), "
            f"{len(data.sensors_x)} {data.sensor_kind} sensors, excitation by {where}"
        )
    return 0


def _cmd_frf(args: argparse.Namespace) -> int:
    from cmr_kb.measure import FRFData, estimate_frf, read_measurement, write_measurement

    check_output_path(args.output, "FRF file", (".npz", ".uff", ".unv"))
    data = read_measurement(args.data)
    if isinstance(data, FRFData):
        raise CmrKbError(f"{args.data}: already holds FRFs")
    frf = estimate_frf(data, args.estimator, args.nperseg)
    if args.nperseg is not None and frf.window == "exponential":
        print("warning: --nperseg is not used for an impulse record (one block per blow)", file=sys.stderr)
    write_measurement(frf, args.output)
    summary = {
        "output": str(args.output),
        "lines": len(frf.f),
        "df_hz": frf.df,
        "estimator": frf.estimator,
        "mean_coherence": float(frf.coherence.mean()),
        "window": frf.window,
        "window_decay_per_s": frf.window_decay,
    }
    if args.json:
        print_json(summary)
    else:
        window = (
            f", exponential window (decay {frf.window_decay:.4g} 1/s, taken off the poles by modal)"
            if frf.window == "exponential"
            else ""
        )
        print(
            f"wrote {args.output}: {frf.estimator}, {len(frf.f)} lines, df = {frf.df:.4g} Hz, "
            f"mean coherence {summary['mean_coherence']:.3f}{window}"
        )
    return 0


def _cmd_modal(args: argparse.Namespace) -> int:
    from cmr_kb.measure import modal_analysis, read_measurement, write_packet

    if args.output.suffix.lower() not in (".toml", ".json", ".uff", ".unv"):
        raise CmrKbError(f"{args.output}: a packet is .toml, .json or .uff")
    check_output_path(args.output, "packet")
    if args.plot is not None:
        check_output_path(args.plot, "plot")
    frf, extraction = modal_analysis(
        read_measurement(args.data), fmax=args.fmax, method=args.method, n_modes=load_kb(args).header.modes
    )
    packet = extraction.packet(args.modes, source=str(args.data))
    if args.plot is not None:
        from cmr_kb.measure.plot import plot_extraction

        plot_extraction(frf, extraction, args.plot)
    write_packet(packet, args.output)
    # coherence: NaN for modes from responses alone (no force to explain them by), null in JSON.
    rows = [
        {
            "frequency_hz": m.frequency_hz,
            "damping": m.damping,
            "mpc": m.mpc,
            "coherence": None if m.coherence != m.coherence else m.coherence,
            "neighbour_mac": nm,
        }
        for m, nm in zip(extraction.modes, extraction.neighbour_mac)
    ]
    scaling = {
        "scaling": packet.scaling,
        "driving_point_x": packet.driving_point_x,
        "scaling_method": packet.scaling_method,
    }
    if args.json:
        print_json(
            {
                "output": str(args.output),
                "method": args.method,
                "modes": rows,
                **scaling,
                "warnings": extraction.warnings,
            }
        )
        return 0
    for warning in extraction.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"{'mode':>4} {'f [Hz]':>10} {'zeta':>8} {'MPC':>6} {'coh':>6} {'MACn':>6}")
    for i, r in enumerate(rows, start=1):
        coherence = "-" if r["coherence"] is None else f"{r['coherence']:.3f}"
        print(
            f"{i:>4} {r['frequency_hz']:>10.4f} {r['damping']:>8.5f} {r['mpc']:>6.3f} {coherence:>6} "
            f"{r['neighbour_mac']:>6.3f}"
        )
    print(f"shapes: {str(packet.scaling).replace('_', ' ')} ({packet.scaling_method})")
    print(f"wrote {args.output}")
    return 0
