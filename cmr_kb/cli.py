"""The ``cmr-kb`` command.  Thin: it parses arguments, calls the library, prints.

Every user mistake (missing file, malformed knowledge file or packet, unknown
frame) ends with one line per problem on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Mapping, NoReturn, Sequence, TextIO

from cmr_kb import __version__
from cmr_kb.errors import CmrKbError, InputFormatError, KnowledgeFileError, PacketError, shorten_quotes
from cmr_kb.inputs import check_output_path, internal_error_line, os_error_line

if TYPE_CHECKING:  # the commands import the library where they use it (a fast --help)
    from cmr_kb.kb import KnowledgeBase
    from cmr_kb.kb.edit import EditResult
    from cmr_kb.loop import Study
    from cmr_kb.modal import ModalPacket

__all__ = ["main", "build_parser"]

EXIT_USER_ERROR = 2
#: An internal error (a bug in cmr-kb, not the user's input); an interrupt (128 + SIGINT).
EXIT_INTERNAL_ERROR = 70
EXIT_INTERRUPTED = 130

#: Event types ``log show --type`` accepts (``memory``: the monitor's working memory after each packet).
EVENT_TYPES = ("packet", "decision", "identification", "design", "swap", "retune", "memory")


def _positive_number(text: str) -> float:
    """argparse type: a positive finite number (inf, nan, 0 and negatives are refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, not {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a positive finite number, not {text}")
    return value


def _whole_number(low: int, high: int | None, meaning: str) -> Callable[[str], int]:
    """argparse type: a whole number in [low, high] (high None: no upper bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, not {text!r}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"must be {meaning}, not {text}")
        return value

    return parse


#: A seed for numpy's SeedSequence; samples per Welch segment.
_seed = _whole_number(0, 2**63 - 1, "between 0 and 2^63 - 1")
_segment_length = _whole_number(8, None, "at least 8 samples")


def _kb_option(parser: argparse.ArgumentParser, top: bool) -> None:
    # On the top parser it sets the default; on subcommands SUPPRESS keeps an
    # earlier `cmr-kb --kb X sub` from being reset by the subparser.
    parser.add_argument(
        "--kb",
        metavar="PATH",
        type=_knowledge_ref,
        default=None if top else argparse.SUPPRESS,
        help=f"knowledge file, or a shipped one by name ({_shipped_names('knowledge', 'beams')}; default: beams)",
    )


def _knowledge_ref(text: str) -> Path:
    """``--kb``: a path as given, or the shipped knowledge file of that name (``lab_beams``)."""
    from cmr_kb.kb.paths import shipped_data_dir

    path = Path(text)
    if path.exists() or path.suffix or len(path.parts) != 1:
        return path
    shipped = shipped_data_dir("knowledge", "beams.toml") / f"{text}.toml"
    return shipped if shipped.is_file() else path


class _Parser(argparse.ArgumentParser):
    """argparse, with a usage error said in one line (exit 2) like every other user mistake."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USER_ERROR, f"{self.prog}: {message} (see {self.prog} --help)\n")


class _HelpFormatter(argparse.HelpFormatter):
    """Adds "(default: X)" to an option whose help does not already say its default."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            not action.option_strings
            or "default" in text
            or default is None
            or default is False
            or default is argparse.SUPPRESS
            or default == []
            or action.nargs == 0
        ):
            return text
        return f"{text} (default: %(default)s)".strip()


def _use_help_formatter(parser: argparse.ArgumentParser) -> None:
    """Every parser and subparser shows defaults the same way."""
    parser.formatter_class = _HelpFormatter
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _use_help_formatter(child)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cmr-kb``."""
    parser = _Parser(
        prog="cmr-kb",
        description="Controller model replacement for flexible structures: knowledge base, "
        "model search, identification.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="on an internal error (a bug), show its Python traceback")
    _kb_option(parser, top=True)
    # Not required: a bare `cmr-kb` (or `cmr-kb kb`) prints its help (see main).
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_kb_parsers(sub)
    _add_modes_parser(sub)
    _add_measure_parsers(sub)
    _add_identify_parser(sub)
    _add_design_parser(sub)
    _add_rules_parsers(sub)
    _add_loop_parsers(sub)
    _add_log_parsers(sub)
    _add_tui_parser(sub)
    _use_help_formatter(parser)
    return parser


def _add_kb_parsers(sub: argparse._SubParsersAction[_Parser]) -> None:
    """`kb`: check, tree, show, order, lint and the knowledge-file edits."""
    kb = sub.add_parser("kb", help="inspect and check knowledge files")
    _kb_option(kb, top=False)
    kb_sub = kb.add_subparsers(dest="kb_command", metavar="ACTION")
    check = kb_sub.add_parser("check", help="validate a knowledge file (exit 0 when valid, 2 when not)")
    _kb_option(check, top=False)
    check.add_argument("path", nargs="?", type=Path, help="file to check (default: --kb)")
    check.add_argument(
        "--deep",
        action="store_true",
        help="also estimate, per model, the EI error delta of Theorem 2 below which best-first "
        "still selects it (with mode shapes, and from frequencies alone)",
    )
    check.add_argument("--json", action="store_true", help="with --deep: print the table as JSON")
    tree = kb_sub.add_parser("tree", help="the discrimination net, with levels of abstraction")
    _kb_option(tree, top=False)
    tree.add_argument("--json", action="store_true", help="print JSON")
    show = kb_sub.add_parser("show", help="a frame's effective slots and where they come from")
    _kb_option(show, top=False)
    show.add_argument("name", help="frame name")
    show.add_argument("--json", action="store_true", help="print JSON")
    order = kb_sub.add_parser(
        "order",
        help="the recovery check: best-first search finds every model from its own response "
        "(exit 1 when it misses one)",
    )
    _kb_option(order, top=False)
    order.add_argument("--json", action="store_true", help="print JSON")
    lint = kb_sub.add_parser(
        "lint", help="lint the model space: ordering, distinct responses, epsilon (exit 1 when any finding is an error)"
    )
    _kb_option(lint, top=False)
    lint.add_argument("--json", action="store_true", help="print JSON")
    _add_edit_parsers(kb_sub)
    check.set_defaults(func=_cmd_kb_check)
    tree.set_defaults(func=_cmd_kb_tree)
    show.set_defaults(func=_cmd_kb_show)
    order.set_defaults(func=_cmd_kb_order)
    lint.set_defaults(func=_cmd_kb_lint)


def _add_modes_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    """`modes`: a model's natural frequencies and mode shapes."""
    modes = sub.add_parser("modes", help="natural frequencies and mode shapes of a model")
    _kb_option(modes, top=False)
    modes.add_argument("name", help="frame name")
    modes.add_argument("--modes", type=int, default=None, metavar="N", help="number of modes (default: NM)")
    modes.add_argument("--json", action="store_true", help="print JSON")
    modes.set_defaults(func=_cmd_modes)


def _add_measure_parsers(sub: argparse._SubParsersAction[_Parser]) -> None:
    """The measurement commands: `simulate`, `frf`, `modal`."""
    sim = sub.add_parser("simulate", help="simulate a modal test of a plant made from a frame")
    _kb_option(sim, top=False)
    sim.add_argument("frame", help="frame the plant is made from, or a plant TOML file")
    sim.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SLOT=VALUE",
        help="override a numeric slot of the plant (repeatable), e.g. --set EI=8.27",
    )
    sim.add_argument(
        "--elements",
        type=_whole_number(1, 2000, "between 1 and 2000 (a knowledge file's limit)"),
        default=None,
        help="plant mesh, at most 2000 (default 4x the frame's)",
    )
    sim.add_argument("--damping-ratio", type=float, default=None, metavar="Z", help="modal damping ratio of the plant")
    # The old spelling, kept working (one name per quantity: damping_ratio).
    sim.add_argument("--damping", dest="damping_ratio", type=float, default=None, help=argparse.SUPPRESS)
    sim.add_argument(
        "--excitation", choices=("impulse", "random", "burst", "sweep"), default="random", help="the force signal"
    )
    sim.add_argument("--duration", type=_positive_number, default=None, metavar="S", help="record length [s]")
    sim.add_argument("--fs", type=_positive_number, default=None, metavar="HZ", help="sample rate [Hz]")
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

    frf = sub.add_parser("frf", help="estimate FRFs from time data")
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

    modal = sub.add_parser("modal", help="extract modes from time data or FRFs into a modal packet")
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


def _add_identify_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    """`identify`: the model search, the identification cycle, EST."""
    ident = sub.add_parser("identify", help="find the model that best matches a modal packet or a measurement")
    _kb_option(ident, top=False)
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


def _add_design_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    """`design`: the output-feedback gain."""
    design = sub.add_parser("design", help="design an optimal output-feedback gain and judge it on the plant")
    _kb_option(design, top=False)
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
        default="auto",
        metavar="VALUE",
        help="control weight, R = VALUE I; 'auto' (default): the largest r whose closed loop damps "
        "the first mode to 0.05 (see docs/guides/control.md)",
    )
    design.add_argument(
        "--rate-hz",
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
        default=None,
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
    design.add_argument("--modes", type=int, default=None, metavar="N", help="elastic modes in the design model")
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
        default=[],
        metavar="SLOT=VALUE",
        dest="plant_set",
        help="override a numeric slot of the actual plant (repeatable), e.g. --plant-set EI=8.27",
    )
    design.add_argument(
        "--plant-elements",
        type=int,
        default=None,
        metavar="N",
        help="elements of the plant mesh (default 4x the model's)",
    )
    design.add_argument("--json", action="store_true", help="print JSON")
    design.add_argument(
        "--plot", type=Path, default=None, metavar="OUT.png", help="plot the impulse response (needs matplotlib)"
    )
    design.add_argument(
        "--export", type=Path, default=None, metavar="OUT.json", help="write design model and closed loops as arrays"
    )
    design.set_defaults(func=_cmd_design)


def _add_rules_parsers(sub: argparse._SubParsersAction[_Parser]) -> None:
    """`rules` (test, list, why-not) and `monitor`."""
    # No top-level --kb here: a rule test names its own knowledge file; `list` and `why-not`
    # take their own --kb for a file's [[rules]].
    rules = sub.add_parser("rules", help="the monitoring and decision rules")
    rules_sub = rules.add_subparsers(dest="rules_command", metavar="ACTION")
    rtest = rules_sub.add_parser("test", help="run scripted rule tests (TOML); exit 1 when any fails")
    rtest.add_argument("files", nargs="+", type=Path, help="rule-test files")
    rlist = rules_sub.add_parser("list", help="the rules, their salience and because-text")
    rlist.add_argument("--json", action="store_true", help="print JSON")
    # dest rules_kb: `rules` reads no knowledge file otherwise, and main refuses a plain --kb there.
    rlist.add_argument(
        "--kb",
        type=Path,
        default=None,
        dest="rules_kb",
        metavar="PATH",
        help="also list the [[rules]] of this knowledge file (default: the shipped beams.toml)",
    )
    rwhy = rules_sub.add_parser("why-not", help="why a rule did not fire on a packet of a monitor log")
    rwhy.add_argument("rule", help="rule name (see `cmr-kb rules list`)")
    rwhy.add_argument(
        "--log", type=Path, required=True, metavar="FILE", help="event log written by `cmr-kb monitor --log`"
    )
    rwhy.add_argument("--seq", type=int, required=True, metavar="N", help="packet number (from 0)")
    rwhy.add_argument("--json", action="store_true", help="print JSON")
    rwhy.add_argument(
        "--kb",
        type=Path,
        default=None,
        dest="rules_kb",
        metavar="PATH",
        help="the knowledge file the monitor ran with, for its [[rules]] (default: the shipped beams.toml)",
    )

    monitor = sub.add_parser("monitor", help="run the monitor over a sequence of modal packets")
    _kb_option(monitor, top=False)
    monitor.add_argument("packets", nargs="+", type=Path, help="packet files, in time order")
    monitor.add_argument("--model", required=True, help="the model the controller in use was designed for")
    monitor.add_argument("--period", type=_positive_number, default=1.0, help="time between packets [s] (default 1)")
    monitor.add_argument(
        "--sensing",
        choices=("moment-rate", "disp-vel"),
        default="moment-rate",
        help="instrumentation of the controllers the monitor designs",
    )
    monitor.add_argument("--log", type=Path, default=None, metavar="FILE", help="append events to a JSON-lines log")
    monitor.add_argument("--json", action="store_true", help="print the decisions as JSON")
    rtest.set_defaults(func=_cmd_rules_test)
    rlist.set_defaults(func=_cmd_rules_list)
    rwhy.set_defaults(func=_cmd_rules_why_not)
    monitor.set_defaults(func=_cmd_monitor)


def _add_loop_parsers(sub: argparse._SubParsersAction[_Parser]) -> None:
    """The adaptive loop: `run`, `demo`, `campaign`."""
    runp = sub.add_parser(
        "run",
        help="the adaptive loop in time: CMR vs EST vs Fixed on a scenario (the main job; exit 1 when a loop diverged)",
    )
    _kb_option(runp, top=False)
    runp.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help=f"scenario file or shipped scenario name ({_shipped_names('scenarios', 'siso_sequence')}; "
        "default: siso_sequence; a fault case as faults/NAME)",
    )
    runp.add_argument(
        "--method",
        default=None,
        metavar="M[,M]",
        help="methods to run, comma-separated (default: the scenario's; available: cmr, est, fixed)",
    )
    runp.add_argument(
        "--report",
        type=Path,
        default=None,
        metavar="DIR",
        help="write report.md, results.json and PNG figures into DIR",
    )
    runp.add_argument("--json", action="store_true", help="print the results as JSON (with the verdict)")
    runp.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    runp.add_argument(
        "--verbose",
        action="store_true",
        help="print each method's whole log, packet by packet (h, status, every decision) instead of "
        "its notable events",
    )
    camp = sub.add_parser(
        "campaign",
        help="thousands of trials on Dask: identification accuracy, false alarms, "
        "parameter errors, loop scenarios; resumable",
    )
    _kb_option(camp, top=False)
    camp.add_argument(
        "spec",
        help=f"campaign file (TOML) or shipped campaign name ({_shipped_names('campaigns', 'identification_accuracy')})",
    )
    camp.add_argument(
        "--workers",
        type=int,
        default=2,
        help="worker processes of a local Dask cluster (default 2; 0 runs in this process)",
    )
    camp.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="use a running Dask scheduler (tcp://HOST:PORT) instead of a local cluster",
    )
    camp.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="results directory (default: NAME.campaign beside the working directory); a rerun resumes there",
    )
    camp.add_argument("--report", type=Path, default=None, metavar="DIR", help="write report.md and PNGs into DIR")
    camp.add_argument(
        "--by",
        default=None,
        metavar="AXIS[,AXIS]",
        help="summarise per these grid axes, pooling the others (default: every axis)",
    )
    camp.add_argument("--json", action="store_true", help="print the summary as JSON")
    demo = sub.add_parser("demo", help="run the default scenario and print the comparison table")
    _kb_option(demo, top=False)
    runp.set_defaults(func=_cmd_run)
    demo.set_defaults(func=_cmd_demo)
    camp.set_defaults(func=_cmd_campaign)


def _add_log_parsers(sub: argparse._SubParsersAction[_Parser]) -> None:
    """`log show`: event logs."""
    logp = sub.add_parser("log", help="event logs")
    log_sub = logp.add_subparsers(dest="log_command", metavar="ACTION")
    show = log_sub.add_parser("show", help="print an event log readably")
    show.add_argument("file", type=Path)
    show.add_argument(
        "--type",
        dest="types",
        action="append",
        default=None,
        choices=EVENT_TYPES,
        metavar="TYPE",
        help=f"only events of this type ({', '.join(EVENT_TYPES)}); repeatable",
    )
    show.set_defaults(func=_cmd_log_show)


def _add_tui_parser(sub: argparse._SubParsersAction[_Parser]) -> None:
    """`tui`: the terminal user interface."""
    tui = sub.add_parser("tui", help="open the terminal user interface")
    _kb_option(tui, top=False)
    tui.add_argument("--packet", type=Path, default=None, help="packet to load on the Identify screen")
    tui.set_defaults(func=_cmd_tui)


def _add_edit_parsers(kb_sub: argparse._SubParsersAction[_Parser]) -> None:
    """The knowledge-file edit commands: new, add, set, unset, rm, mv, rename."""
    new = kb_sub.add_parser("new", help="write a new knowledge file: minimal, or a copy (--from default|FILE)")
    new.add_argument("path", type=Path, help="file to create (never overwritten)")
    new.add_argument(
        "--from",
        dest="source",
        default=None,
        metavar="default|FILE",
        help="copy this knowledge file instead (default: the shipped one)",
    )
    new.add_argument("--json", action="store_true", help="print what changed as JSON")
    new.set_defaults(func=_cmd_kb_new)
    edits = {
        "add": "add a frame under a parent",
        "set": "set a frame's own slot values",
        "unset": "remove a frame's own slot values (it inherits them again)",
        "rm": "remove a frame (refused while it has children, unless --reparent)",
        "mv": "move a frame under another parent",
        "rename": "rename a frame and every is_a that names it",
    }
    parsers = {}
    for name, text in edits.items():
        parsers[name] = kb_sub.add_parser(
            name, help=f"{text}; validated as a whole file, comments kept, previous version in PATH.bak"
        )
        _kb_option(parsers[name], top=False)
        parsers[name].add_argument("--json", action="store_true", help="print what changed as JSON")
        parsers[name].set_defaults(func=_cmd_kb_edit)
    parsers["add"].add_argument("name", help="new frame")
    parsers["add"].add_argument("--is-a", required=True, metavar="PARENT", help="parent frame")
    parsers["add"].add_argument("--doc", default=None, help="free text")
    parsers["add"].add_argument(
        "--set",
        dest="slots",
        action="append",
        default=[],
        metavar="SLOT=VALUE",
        help="own slot value (repeatable); VALUE is TOML, a bare word a string",
    )
    parsers["set"].add_argument("name", help="frame")
    parsers["set"].add_argument("slots", nargs="*", metavar="SLOT=VALUE", help="VALUE is TOML, a bare word a string")
    parsers["set"].add_argument("--doc", default=None, help="new free text")
    parsers["unset"].add_argument("name", help="frame")
    parsers["unset"].add_argument("slots", nargs="+", metavar="SLOT")
    parsers["rm"].add_argument("name", help="frame")
    parsers["rm"].add_argument("--reparent", action="store_true", help="move its children to its parent")
    parsers["mv"].add_argument("name", help="frame")
    parsers["mv"].add_argument("--is-a", required=True, metavar="PARENT", help="new parent frame")
    parsers["rename"].add_argument("name", metavar="OLD", help="frame")
    parsers["rename"].add_argument("new_name", metavar="NEW", help="new name")


def _knowledge_path(args: argparse.Namespace) -> Path:
    from cmr_kb.kb import default_knowledge_path

    return args.kb if args.kb is not None else default_knowledge_path()


def _load(args: argparse.Namespace) -> KnowledgeBase:
    from cmr_kb.kb import load_knowledge

    return load_knowledge(_knowledge_path(args))


def _shipped_names(folder: str, marker: str) -> str:
    """The shipped input files of ``folder`` (scenarios, campaigns) by name, for the help."""
    from cmr_kb.kb.paths import shipped_data_dir, shipped_names

    return ", ".join(shipped_names(shipped_data_dir(folder, f"{marker}.toml")))


def _print_json(data: Any) -> None:
    """Print ``data`` as JSON, with null where a number is infinite or NaN (JSON has neither)."""
    from cmr_kb.inputs import json_ready

    print(json.dumps(json_ready(data), indent=2, allow_nan=False))


def _cmd_kb_check(args: argparse.Namespace) -> int:
    from cmr_kb.kb import DiscriminationNet, load_knowledge

    path = args.path or _knowledge_path(args)
    kb = load_knowledge(path)
    net = DiscriminationNet.from_knowledge(kb)
    if not args.deep:
        print(f"{path}: valid: {len(kb)} frames, {net.models_in_space} models, {net.depth} levels")
        return 0
    from cmr_kb.identify.robustness import parameter_error_bounds

    tables = {
        "shapes": parameter_error_bounds(kb, max_delta=0.9, step=0.01),
        "frequencies_only": parameter_error_bounds(kb, max_delta=0.9, step=0.01, shapes=False),
    }
    if args.json:
        _print_json({"file": str(path), "slot": "EI", **{k: [r.to_dict() for r in v] for k, v in tables.items()}})
        return 0
    print(f"{path}: valid: {len(kb)} frames, {net.models_in_space} models, {net.depth} levels")
    print(
        "parameter-error bound delta (Theorem 2): the largest relative error in every model's EI with "
        "which best-first\nstill selects the model from its own response (0.9: none within +-90%; 0: not selected even at the file's EI)"
    )
    print(f"{'model':<12} {'with shapes':>12}  {'taken beyond':<14} {'frequencies only':>16}  {'taken beyond':<14}")
    for a, b in zip(tables["shapes"], tables["frequencies_only"]):
        print(f"{a.model:<12} {a.delta:>12.2f}  {a.beyond or '-':<14} {b.delta:>16.2f}  {b.beyond or '-':<14}")
    return 0


def _cmd_kb_lint(args: argparse.Namespace) -> int:
    from cmr_kb.identify.lint import lint_knowledge

    report = lint_knowledge(_load(args))
    if args.json:
        _print_json(report.to_dict())
        return 1 if report.errors else 0
    print(
        "separation between the models of each branch, Delta h (J, Eq. 22); "
        "Eq. 23 wants each level's largest <= the smallest above it"
    )
    print(f"{'level':>5} {'pairs':>5} {'smallest':>9}  {'pair':<24} {'largest':>9}  {'pair':<24}")
    for s in report.levels:
        print(
            f"{s.level:>5} {s.pairs:>5} {s.smallest:>9.3g}  {' vs '.join(s.smallest_pair):<24} "
            f"{s.largest:>9.3g}  {' vs '.join(s.largest_pair):<24}"
        )
    for f in report.findings:
        print(f"{f.severity}: [{f.check}] {f.message}")
        if f.remedy:
            print(f"    {f.remedy}")
    print(f"{report.errors} errors, {report.warnings} warnings")
    return 1 if report.errors else 0


def _cmd_kb_new(args: argparse.Namespace) -> int:
    from cmr_kb.kb.edit import create_knowledge_file

    check_output_path(args.path, "knowledge file")
    return _report_edit(args, create_knowledge_file(args.path, args.source))


def _cmd_kb_edit(args: argparse.Namespace) -> int:
    from cmr_kb.kb.edit import KnowledgeEditor, parse_slot_assignment

    if args.kb is None:
        raise CmrKbError(
            f"kb {args.kb_command}: name the file to edit with --kb PATH (the shipped file is "
            "never edited; copy it first with `cmr-kb kb new --from default PATH`)"
        )
    editor = KnowledgeEditor(args.kb)
    action = args.kb_command
    if action == "add":
        editor.add(args.name, args.is_a, args.doc, dict(parse_slot_assignment(s) for s in args.slots))
    elif action == "set":
        if not args.slots and args.doc is None:
            raise CmrKbError("kb set: give SLOT=VALUE or --doc")
        editor.set(args.name, dict(parse_slot_assignment(s) for s in args.slots), args.doc)
    elif action == "unset":
        editor.unset(args.name, args.slots)
    elif action == "rm":
        editor.remove(args.name, args.reparent)
    elif action == "mv":
        editor.move(args.name, args.is_a)
    else:
        editor.rename(args.name, args.new_name)
    return _report_edit(args, editor.save())


def _report_edit(args: argparse.Namespace, result: EditResult) -> int:
    if args.json:
        _print_json(result.to_dict())
        return 0
    if result.action == "new":
        print(f"wrote {result.path} ({'a copy of ' + result.changes[0]['new'] if args.source else 'minimal'})")
        return 0
    if result.through is not None:
        print(f"{result.through} is a symbolic link: edited the file it points to, {result.path}")
    for change in result.changes:
        where = ".".join(str(p) for p in (change["frame"], change["key"]) if p is not None)
        print(f"{result.path}: {result.action} {where}: {change['old']!r} -> {change['new']!r}")
    if result.backup is not None:
        print(f"previous version kept as {result.backup}")
    return 0


def _cmd_kb_tree(args: argparse.Namespace) -> int:
    from cmr_kb.kb import DiscriminationNet

    kb = _load(args)
    net = DiscriminationNet.from_knowledge(kb)
    data = net.to_dict()
    if args.json:
        _print_json(data)
        return 0
    print(
        f"{kb.header.name}: {data['models_in_space']} models in {data['levels']} levels; "
        f"characteristics: {', '.join(data['characteristics'])}"
    )
    print(f"{'frame':<24} {'level':>5} {'LA':>3}")
    for row in data["frames"]:
        label = "  " * row["depth"] + row["name"] + ("" if row["candidate"] else " (root)")
        print(f"{label:<24} {row['level']:>5} {row['level_of_abstraction']:>3}")
    inh = data["inheritance"]
    print(
        f"stored slot values: {inh['values_without_inheritance']} without inheritance (every model "
        f"stores all its slots; the paper's Eq. 6), {inh['values_with_inheritance']} with (each frame stores "
        f"only what it adds; Eq. 7), {100 * inh['saved_fraction']:.0f}% saved"
    )
    return 0


def _cmd_kb_show(args: argparse.Namespace) -> int:
    from cmr_kb.structures import describe_frame

    data = describe_frame(_load(args), args.name)
    if args.json:
        _print_json(data)
        return 0
    print(
        f"{data['name']} (is_a {data['parent'] or '-'}; level {data['level']}, "
        f"level of abstraction {data['level_of_abstraction']})"
    )
    if data["doc"]:
        print(f"  {data['doc']}")
    width = max(len(s) for s in data["slots"]) if data["slots"] else 4
    for slot, sv in data["slots"].items():
        mark = "own" if sv["from"] == data["name"] else f"from {sv['from']}"
        print(f"  {slot:<{width}} = {json.dumps(sv['value'])}   [{mark}]")
    for slot, value in data["defaults"].items():
        print(f"  {slot:<{width}} = {json.dumps(value)}   [default]")
    return 0


def _cmd_kb_order(args: argparse.Namespace) -> int:
    from cmr_kb.identify import check_ordering

    report = check_ordering(_load(args))
    if args.json:
        _print_json(report.to_dict())
        return 0
    print(f"{'model':<12} {'found':<12} {'margin':>8} {'rival':<12} {'nearest':<12} {'separation':>10}")
    for r in report.rows:
        print(f"{r.model:<12} {r.found:<12} {r.margin:>8.3f} {r.rival:<12} {r.nearest:<12} {r.separation:>10.3f}")
    verdict = (
        "recovery check passed: best-first finds every model from its own response"
        if report.recovers_every_model
        else "recovery check FAILED: best-first misses the models above"
    )
    print(
        f"{verdict}; least separation (J between two models) {report.least_separation:.3f}, epsilon "
        f"{report.epsilon:g} ({'<=' if report.epsilon_ok else '>'} half of it; at most half is the paper's "
        f"condition, Eq. 26, for a packet to match one model only)"
    )
    return 0 if report.recovers_every_model else 1


def _cmd_modes(args: argparse.Namespace) -> int:
    from cmr_kb.structures import describe_modes

    if args.modes is not None and args.modes < 1:
        raise CmrKbError("--modes must be at least 1")
    data = describe_modes(_load(args), args.name, args.modes)
    if args.json:
        _print_json(data)
        return 0
    print(
        f"{data['frame']}: {data['elements']} elements"
        + (f", {data['rigid_body_modes']} rigid-body mode(s) not listed" if data["rigid_body_modes"] else "")
    )
    print("sensors_x [m]: " + ", ".join(f"{x:g}" for x in data["sensors_x"]))
    for i, (w, f, shape) in enumerate(zip(data["omega_rad_s"], data["freq_hz"], data["mode_shapes"]), start=1):
        print(f"  mode {i}: {f:10.4f} Hz  {w:10.4f} rad/s   shape: " + " ".join(f"{v:+.4f}" for v in shape))
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from cmr_kb.identify import identify_model
    from cmr_kb.measure import load_packet
    from cmr_kb.modal import ModalPacket

    kb = _load(args)
    suffix = args.packet.suffix.lower()
    measurement = suffix in (".npz", ".csv")
    if suffix in (".uff", ".unv"):
        from cmr_kb.measure.uff import read_uff

        measurement = not isinstance(read_uff(args.packet), ModalPacket)
    parametric = args.params or args.est is not None
    if not parametric and (args.prior or args.mck is not None or args.mass_normalized):
        raise CmrKbError("--prior, --mck and --mass-normalized go with --params or --est")
    if args.params and args.est is not None:
        raise CmrKbError("--params runs the identification cycle and --est the EST baseline: choose one")
    mass_normalized = args.mass_normalized
    if measurement:
        from cmr_kb.measure import modal_analysis, read_measurement

        data = read_measurement(args.packet)
        _, extraction = modal_analysis(data, n_modes=kb.header.modes)
        packet = extraction.packet(kb.header.modes, source=str(args.packet))
        warnings = list(extraction.warnings)  # with too few modes for J among them
    else:
        from cmr_kb.measure import mode_count_warning

        packet = load_packet(args.packet)
        warnings = [w for w in [mode_count_warning(len(packet.omega), kb.header.modes)] if w]
    # The packet records its scaling: unit modal mass when the extraction had a measured force
    # and a sensor at the driving point (a packet file from `modal` keeps it).
    mass_normalized = mass_normalized or packet.mass_normalized
    if parametric:
        for warning in warnings:
            print(f"warning: {warning}", file=sys.stderr)
        return _identify_parameters(args, kb, packet, mass_normalized)
    result = identify_model(kb, packet, args.search)
    if args.json:
        _print_json({**result.to_dict(), "warnings": warnings})
        return 0
    for warning in warnings:
        print(f"warning: {warning}", file=sys.stderr)
    for step in result.trace:
        print(f"step {step.step}: {step.action}\n    queue: {step.queue_text}")
    verdict = "match" if result.match else f"no model within epsilon = {result.epsilon:g}; best found"
    if result.weak:
        verdict = (
            f"WEAK {verdict}: J on {result.modes_used} of the {kb.header.modes} modes, "
            "which may not single out one model"
        )
    print(f"model: {result.model}  J = {result.J:.4g}  ({verdict})")
    print(f"{result.search}: {result.evaluations} of {result.models_in_space} models evaluated")
    return 0


def _design_r(text: str) -> float | str:
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise CmrKbError(f"--r {text!r}: expected a positive number or 'auto'") from None


def _identify_parameters(
    args: argparse.Namespace, kb: KnowledgeBase, packet: ModalPacket, mass_normalized: bool
) -> int:
    """``identify --params`` (the cycle) or ``identify --est`` (EST), printed or as JSON."""
    from cmr_kb.identify import estimate_est, identify_cycle, reduced_model, write_reduced_model
    from cmr_kb.measure.plant import parse_assignments

    try:
        # Checked by the parameter identification, which names the slot and its bounds.
        prior = parse_assignments(args.prior)
    except CmrKbError as exc:
        raise CmrKbError(f"--prior: {exc}") from None
    if args.mck is not None and args.mck.suffix.lower() != ".npz":
        raise CmrKbError(f"--mck {args.mck}: the MCK model is written as .npz")
    if args.mck is not None:
        check_output_path(args.mck, "MCK model")
    cycles = []
    if args.est is not None:
        form = args.est or kb.candidates()[0]
        kb.frame(form)
        fit = estimate_est(kb, packet, form, prior=prior, mass_normalized=mass_normalized)
        data = {**fit.to_dict(), "method": "EST", "match": fit.J <= kb.header.epsilon}
    else:
        result = identify_cycle(kb, packet, search=args.search, prior=prior, mass_normalized=mass_normalized)
        fit, cycles = result.fit, result.cycles
        data = {**result.to_dict(), "method": "CMR"}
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
        _print_json(data)
        return 0
    for c in cycles:
        competing = ", ".join(f"{m} {j:.3g}" for m, j in sorted(c.competing.items(), key=lambda kv: kv[1]))
        print(
            f"cycle {c.cycle}: search chose {c.search_model} (J = {c.search_J:.4g}); at their own stiffness "
            f"scale: {competing}\n    -> {c.model}, J = {c.J:.4g} after parameter identification"
            + ("" if c.change == float("inf") else f", largest parameter change {c.change:.2e}")
        )
    method = (
        "EST on the a priori form"
        if args.est is not None
        else (f"{len(cycles)} cycle(s), {'converged' if data.get('converged') else 'NOT converged'}")
    )
    verdict = "match" if data["match"] else f"no match within epsilon = {kb.header.epsilon:g}"
    print(f"model: {fit.frame}  J = {fit.J:.4g}  ({verdict}; {method})")
    print(
        f"frequency error {100 * fit.frequency_rms:.3g}% RMS"
        + ("" if fit.mean_mac is None else f", mean MAC {fit.mean_mac:.4f}")
        + (", shapes mass-normalized" if fit.mass_normalized else "")
    )
    print(f"{'parameter':<14} {'value':>12} {'prior':>12} {'stderr':>11}  {'unit':<8} identifiable")
    for slot, row in fit.params_table().items():
        err = "-" if row["stderr"] is None else f"{row['stderr']:.3g}"
        print(
            f"{slot:<14} {row['value']:>12.6g} {row['prior']:>12.6g} {err:>11}  {row['unit']:<8} "
            f"{'yes' if row['identifiable'] else 'NO'}"
        )
    ident = fit.identifiability
    correlated = "; ".join(f"{a} ~ {b} ({rho:+.3f})" for a, b, rho in ident.correlated) or "none"
    print(
        f"identifiability: rank {ident.rank} of {len(fit.free)}, condition "
        f"{ident.condition:.3g}; correlated above 0.95: {correlated}"
    )
    for name, (value, spread) in ident.combinations.items():
        print(f"{name} = {value:.6g} +- {spread:.2g}")
    for note in ident.notes:
        print(f"note: {note}")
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


def _cmd_design(args: argparse.Namespace) -> int:
    from cmr_kb.control import design_controller, format_loop_table
    from cmr_kb.identify import load_identified

    for output, what in ((args.plot, "plot"), (args.export, "export")):
        if output is not None:
            check_output_path(output, what)
    kb = _load(args)
    if args.model.endswith(".json"):
        identified = load_identified(args.model, kb)
        model, parameters = identified.model, identified.parameters
    else:
        kb.frame(args.model)
        model, parameters = args.model, {}
    if args.modes is not None and args.modes < 1:
        raise CmrKbError("--modes must be at least 1")
    if args.plant_elements is not None and not 1 <= args.plant_elements <= 2000:
        raise CmrKbError("--plant-elements must be between 1 and 2000")
    if args.plant is not None:
        kb.frame(args.plant)
    r = _design_r(args.r)
    from cmr_kb.control import rate_from_text

    try:
        rate_hz = rate_from_text(args.rate_hz)
    except CmrKbError as exc:
        raise CmrKbError(f"--rate-hz: {exc}") from None
    from cmr_kb.control import ROLLOFF_FACTOR, rolloff_from_text

    try:
        rolloff = ROLLOFF_FACTOR if args.rolloff is None else rolloff_from_text(args.rolloff)
    except ValueError as exc:
        raise CmrKbError(f"--rolloff: {exc}") from None
    from cmr_kb.measure.plant import parse_overrides

    try:
        plant_parameters = parse_overrides(args.plant_set)
    except CmrKbError as exc:
        raise CmrKbError(f"--plant-set: {exc}") from None
    try:
        report = design_controller(
            kb,
            model,
            sensing=args.sensing,
            pairs=args.pairs,
            q=args.q,
            r=r,
            damping_ratio=args.damping_ratio,
            parameters=parameters,
            n_modes=args.modes,
            plant_frame=args.plant,
            plant_parameters=plant_parameters,
            plant_elements=args.plant_elements,
            rate_hz=rate_hz,
            delay=args.delay,
            rolloff=rolloff,
        )
    except CmrKbError as exc:
        message = str(exc)
        if message.startswith("plant parameters:"):
            message = "--plant-set" + message[len("plant parameters") :]
        elif message.startswith("r = ") or message.startswith("r must"):
            message = "--r: " + message
        raise CmrKbError(message) from None
    if args.plot is not None:
        from cmr_kb.control.plot import plot_response

        plot_response(report, args.plot)
    if args.export is not None:
        _write_json(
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
        _print_json(data)
        return 0
    fb = report.feedback
    settings = data["settings"]
    print(
        f"{model}: {args.sensing}, {settings['pairs']} pair(s), Q = {args.q}, R = {settings['r']:.4g} I, "
        f"zeta = {settings['zeta']:g}"
    )
    print(f"r: {settings['r_choice']}")
    if report.margins is not None:
        m = report.margins
        gm = (">= " if m.gain_margin_is_bound else "") + f"{m.gain_margin_db:.1f}"
        dm = (">= " if m.delay_margin_is_bound else "") + f"{m.delay_margin_samples:.2f}"
        print(
            f"sampled at {report.rate_hz:g} Hz{', one-sample delay' if report.delay else ', no delay'}; on the "
            f"evaluation model ({m.modes} modes of the design mesh): "
            f"{'stable' if m.stable else 'UNSTABLE'}, first-mode damping {m.first_mode_damping:.4f}, gain margin "
            f"{gm} dB, delay margin {dm} samples"
            f"{'' if m.meets_goals else ' (SHORT of 6 dB and 1 sample)'}"
        )
        if report.rolloff_rad_s is not None:
            print(
                f"roll-off filter on every output: first-order low-pass, corner {report.rolloff_rad_s:.4g} rad/s "
                f"({settings['rolloff_factor']:g} x the first elastic mode); G acts on the filtered outputs"
            )
        elif settings.get("rolloff_dropped"):
            dropped = settings["rolloff_dropped"]
            print(
                f"roll-off filter ({dropped['factor']:g} x the first elastic mode) tried and dropped: with it the "
                f"first mode reached only {dropped['first_mode_damping']:.4f}; G acts on the outputs themselves"
            )
    else:
        print("continuous design (no sampling or delay)")

    def _params(values: Mapping[str, Any]) -> str:
        return (
            ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in values.items())
            or "the frame's own slot values"
        )

    print(
        f"design model: {model}, {settings['design_modes']} modes; parameters: {_params(settings['design_parameters'])}"
    )
    print(
        f"actual plant: {settings['plant_frame']}, {settings['plant_elements']} elements; parameters: "
        f"{_params(settings['plant_parameters'])}"
    )
    print(f"inputs: {', '.join(data['inputs'])}; outputs: {', '.join(data['outputs'])}")
    print("G =")
    for row in report.G:
        print("    " + "  ".join(f"{g:+.4e}" for g in row))
    if fb.converged:
        state = "converged"
    else:
        state = "stalled at the round-off of J" if fb.stalled else "NOT converged"
    polish = (
        f" + {fb.polish_steps} Newton steps, estimated gain error {fb.gain_error:.1e}"
        if fb.gain_error is not None
        else ""
    )
    print(f"J = {fb.J:.6g}  ({state} in {fb.iterations} Moerder-Calise steps{polish}, gain residual {fb.residual:.1e})")
    print(format_loop_table(report))
    barely = data["barely_damped_modes"]
    if barely and len(barely) == len(data["added_damping"]):
        print(
            "note: on every mode the closed loop is within 10% of the open-loop damping: "
            "this controller barely damps (lower r, or r = auto)"
        )
    elif barely:
        print(f"note: mode(s) {', '.join(map(str, barely))} (*): closed-loop damping within 10% of open loop")
    plant = data["actual_plant"]
    print(
        f"actual plant ({settings['plant_frame']}, {settings['plant_elements']} elements, "
        f"{plant['states']} states): {'stable' if plant['stable'] else 'UNSTABLE'}, spectral abscissa "
        f"{plant['spectral_abscissa_all_modes']:.4g} 1/s"
    )
    if report.settling_time_s is not None:
        print(
            f"settling time to {data['settling_level']:.0%} of the peak velocity at x = {report.response_x:g} m: "
            f"{report.settling_time_s:.3f} s; peak input {report.peak_input:.4g}, "
            f"effort {report.control_effort:.4g}"
        )
    elif report.settling_bound_s is not None:
        print(
            f"settling time to {data['settling_level']:.0%} of the peak velocity at x = {report.response_x:g} m: "
            f"> {report.settling_bound_s:.1f} s (not settled within the simulated window)"
        )
    else:
        print("settling time: not reached (the closed loop is unstable)")
    return 0


def _write_json(path: Path, data: Any) -> None:
    from cmr_kb.inputs import atomic_output

    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def _cmd_rules_test(args: argparse.Namespace) -> int:
    from cmr_kb.rules.scripted import coverage, run_rule_test

    results = []
    for path in args.files:
        result = run_rule_test(path)
        results.append(result)
        print(f"{'PASS' if result.passed else 'FAIL'} {path}: {result.name}")
        for failure in result.failures:
            print("    " + failure.replace("\n", "\n    "))
    passed = sum(r.passed for r in results)
    missing = coverage(results)
    print(f"rule coverage: {len(missing)} rule(s) fired by no test" + (f": {', '.join(missing)}" if missing else ""))
    print(f"{passed} passed, {len(results) - passed} failed")
    return 0 if passed == len(results) else 1


def _rules_engine(args: argparse.Namespace) -> type:
    """The rule engine of ``rules list`` / ``why-not``: built-in rules and the file's [[rules]]."""
    from cmr_kb.kb import default_knowledge_path, load_knowledge
    from cmr_kb.rules.declarative import engine_class_for

    return engine_class_for(load_knowledge(args.rules_kb or default_knowledge_path()))


def _cmd_rules_list(args: argparse.Namespace) -> int:
    from cmr_kb.rules.declarative import rule_table

    rows = rule_table(_rules_engine(args))
    if args.json:
        _print_json(rows)
        return 0
    for row in sorted(rows, key=lambda r: -r["salience"]):
        origin = "" if row["source"] == "built-in" else f" [{row['source']}]"
        print(f"{row['salience']:>4}  {row['rule']:<34} {row['because']}{origin}")
    return 0


def _cmd_rules_why_not(args: argparse.Namespace) -> int:
    from cmr_kb.rules import read_events
    from cmr_kb.rules.explain import explain_logged_packet

    explanation = explain_logged_packet(
        list(read_events(args.log)), args.rule, args.seq, str(args.log), _rules_engine(args)
    )
    if args.json:
        _print_json(
            {
                "rule": explanation.rule,
                "seq": explanation.seq,
                "fired": explanation.fired,
                "judged_on": explanation.judged_on,
                "reasons": list(explanation.reasons),
            }
        )
        return 0
    print(explanation.text())
    return 0


def _cmd_monitor(args: argparse.Namespace) -> int:
    from cmr_kb.measure import load_packet
    from cmr_kb.rules import EventLog, Monitor, format_event
    from cmr_kb.rules.explain import MEMORY_EVENT, memory_snapshot

    kb = _load(args)
    kb.frame(args.model)
    if not (args.period > 0):
        raise CmrKbError("--period must be positive")
    if not math.isfinite(args.period * max(0, len(args.packets) - 1)):
        raise CmrKbError(
            f"--period {args.period:g}: the last packet's time, {len(args.packets) - 1} x "
            f"{args.period:g} s, is beyond the largest number (about 1.8e308)"
        )
    packets = [load_packet(p) for p in args.packets]  # all read first: nothing runs on a bad file
    if args.log is not None:
        check_output_path(args.log, "event log")
    log = EventLog(args.log)
    try:
        monitor = Monitor(kb, args.model, design_options={"sensing": args.sensing}, log=log)
        # Working memory before the first packet and after each one: `rules why-not` reads them back.
        log.write(MEMORY_EVENT, seq=-1, facts=memory_snapshot(monitor.engine.facts.values()))
        out = []
        for i, packet in enumerate(packets):
            for d in monitor.process(packet, t=i * args.period):
                out.append({"seq": i, "t": i * args.period, **d.to_dict()})
            log.write(MEMORY_EVENT, seq=i, facts=memory_snapshot(monitor.engine.facts.values()))
    finally:
        log.close()
    if args.json:
        _print_json(
            {
                "decisions": out,
                "controller": monitor.controller.model,
                "identifications": monitor.identifications,
                "swaps": monitor.swaps,
                "retunes": monitor.retunes,
            }
        )
        return 0
    for event in log.events:
        if event["type"] not in ("packet", MEMORY_EVENT):
            print(format_event(event))
    print(
        f"controller in use: {monitor.controller.model}; {monitor.identifications} identification(s), "
        f"{monitor.swaps} swap(s), {monitor.retunes} retune(s)"
    )
    return 0


def _cmd_log_show(args: argparse.Namespace) -> int:
    from cmr_kb.rules import format_event, read_events
    from cmr_kb.rules.explain import MEMORY_EVENT

    # Working-memory records are for `rules why-not`; they are shown only when asked for.
    types = args.types or [t for t in EVENT_TYPES if t != MEMORY_EVENT]
    events = [e for e in read_events(args.file) if e["type"] in types]
    for event in events:
        if event["type"] == MEMORY_EVENT:
            facts = "; ".join(
                f"{f.get('__type__')} " + ", ".join(f"{k}={v}" for k, v in f.items() if k != "__type__")
                for f in event.get("facts") or []
            )
            when = "before the first packet" if event.get("seq") == -1 else f"after packet #{event.get('seq')}"
            print(f"{' ' * 13}working memory {when}: {facts}")
            continue
        print(format_event(event))
    return 0


def _progress(label: str) -> Callable[[int, int], None]:
    """A progress callback that rewrites one stderr line: 'label 3/12'."""

    def report(done: int, total: int) -> None:
        print(f"\r{label} {done}/{total}", end="", file=sys.stderr, flush=True)

    return report


def _cmd_simulate(args: argparse.Namespace) -> int:
    from cmr_kb.measure import simulate_test, write_measurement
    from cmr_kb.measure.plant import parse_overrides

    check_output_path(args.output, "measurement", (".npz", ".csv", ".uff", ".unv"))
    kb = _load(args)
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
        progress=_progress("simulating mode") if sys.stderr.isatty() else None,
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
        _print_json(summary)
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
        _print_json(summary)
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
        read_measurement(args.data), fmax=args.fmax, method=args.method, n_modes=_load(args).header.modes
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
        _print_json(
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


def _run_loop(args: argparse.Namespace, scenario: str | None, methods: str | None, seed: int | None) -> Study:
    from cmr_kb.loop import default_scenario_path, load_scenario, run_scenario, study

    loaded = load_scenario(scenario if scenario is not None else default_scenario_path(), knowledge=args.kb)
    names = None
    if methods is not None:
        from cmr_kb.loop import check_methods

        names = check_methods([m.strip() for m in methods.split(",") if m.strip()], "--method")
    if seed is not None and seed < 0:
        raise CmrKbError("--seed must be >= 0")
    tty = sys.stderr.isatty()
    result = study(run_scenario(loaded, names, seed, progress=_progress(f"{loaded.name}: packet") if tty else None))
    if tty:
        print(file=sys.stderr)
    return result


def _cmd_run(args: argparse.Namespace) -> int:
    from cmr_kb.loop import comparison_table, decision_lines, write_report
    from cmr_kb.loop.report import (
        comparison_legend,
        decision_summary,
        divergence_lines,
        packet_log_lines,
        results_document,
    )
    from cmr_kb.loop.verdict import VERDICT_TITLE, verdict, verdict_legend, verdict_summary, verdict_table

    if args.report is not None:
        from cmr_kb.inputs import check_output_folder

        check_output_folder(args.report, "report folder")
    result = _run_loop(args, args.scenario, args.method, args.seed)
    files = write_report(result, args.report) if args.report is not None else None
    if args.json:
        _print_json(results_document(result))
    else:
        lines = packet_log_lines if args.verbose else decision_lines
        for method in result.results:
            print(f"[{method}]")
            for line in lines(result.run, method):
                print(f"  {line}")
        print("What the monitors decided:")
        for method in result.results:
            print(f"  {decision_summary(result.run, method)}")
        print()
        print("Comparison: per configuration and method, the controller in the loop at the configuration's end")
        print(comparison_table(result))
        for line in divergence_lines(result):
            print(line)
        for line in comparison_legend(result):
            print(f"  {line}")
        print()
        verdicts = verdict(result)
        print(VERDICT_TITLE)
        print(verdict_table(verdicts))
        print(verdict_summary(verdicts))
        for line in verdict_legend(result.run.dt):
            print(f"  {line}")
        print(f"CPU time {result.run.cpu_s:.1f} s")
    if files is not None:
        print(f"wrote {', '.join(files.files)} in {files.directory}", file=sys.stderr)
        if files.note:
            print(f"cmr-kb: figures not written: {files.note}", file=sys.stderr)
    # A loop that diverged is the run's outcome, for a script as for the table: exit status 1.
    diverged = [m for m in result.run.methods if result.run.runs[m].diverged_at is not None]
    return 1 if diverged else 0


def _cmd_campaign(args: argparse.Namespace) -> int:
    from cmr_kb.campaign.report import summarize, summary_table, write_campaign_report
    from cmr_kb.campaign.run import run_campaign
    from cmr_kb.campaign.spec import load_campaign
    from cmr_kb.inputs import check_output_folder

    if args.report is not None:
        check_output_folder(args.report, "report folder")
    if args.workers < 0:
        raise CmrKbError(f"--workers: {args.workers} is negative (0 runs in this process)")
    loaded = load_campaign(args.spec, args.kb)
    by = [a.strip() for a in args.by.split(",")] if args.by else None
    if by is not None and any(a not in loaded.axes for a in by):
        raise CmrKbError(f"--by: the axes of a {loaded.spec.study} campaign are {', '.join(loaded.axes)}")
    out = check_output_folder(
        args.out if args.out is not None else Path(f"{loaded.spec.name}.campaign"), "results folder"
    )

    def progress(done: int, total: int, failed: int) -> None:
        width = 30
        filled = width * done // max(1, total)
        print(
            f"\r{loaded.spec.name} [{'#' * filled}{'.' * (width - filled)}] {done}/{total} trials"
            + (f", {failed} failed" if failed else ""),
            end="",
            file=sys.stderr,
            flush=True,
        )

    tty = sys.stderr.isatty()
    result = run_campaign(
        loaded, out, workers=args.workers, scheduler=args.scheduler, progress=progress if tty else None
    )
    if tty:
        print(file=sys.stderr)
    rows = summarize(loaded, result.records, by)
    where = f"{args.scheduler}" if args.scheduler else (f"{args.workers} worker(s)" if args.workers else "in process")
    note = (
        f"{result.ran} trial(s) run ({where}) in {result.wall_s:.1f} s wall, {result.trials_cpu_s:.1f} s CPU "
        f"in trials; {result.skipped} already in {out / 'trials.jsonl'}"
    )
    files = write_campaign_report(loaded, result.records, args.report, note) if args.report else None
    if args.json:
        _print_json(
            {
                "name": loaded.spec.name,
                "study": loaded.spec.study,
                "trials": loaded.trial_count,
                "recorded": len(result.records),
                "ran": result.ran,
                "skipped": result.skipped,
                "failed": result.failed,
                "wall_s": result.wall_s,
                "trials_cpu_s": result.trials_cpu_s,
                "results": str(out / "trials.jsonl"),
                "summary": [r.to_dict() for r in rows],
            }
        )
    else:
        print(summary_table(loaded, rows))
        print(note)
    if files is not None:
        print(f"wrote {', '.join(p.name for p in files)} in {args.report}", file=sys.stderr)
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from cmr_kb.loop import comparison_table
    from cmr_kb.loop.verdict import VERDICT_TITLE, verdict, verdict_summary, verdict_table

    result = _run_loop(args, None, None, None)
    print(f"{result.run.scenario.name}: {result.run.scenario.description}")
    print(comparison_table(result))
    verdicts = verdict(result)
    print(VERDICT_TITLE)
    print(verdict_table(verdicts))
    print(verdict_summary(verdicts))
    print(f"CPU time {result.run.cpu_s:.1f} s; `cmr-kb run --report DIR` writes the report and figures")
    return 0


def _cmd_tui(args: argparse.Namespace) -> int:
    from cmr_kb.tui_package import import_tui

    run_app = import_tui("app").run_app

    kb = _load(args)
    packet = None
    if args.packet is not None:
        from cmr_kb.measure import load_packet

        packet = load_packet(args.packet)
    run_app(kb, packet)
    return 0


#: Commands that read no knowledge file: a --kb before them is refused, not ignored.
_WITHOUT_KB = ("frf", "modal", "rules", "log")


def _subparser(parser: argparse.ArgumentParser, command: str | None) -> argparse.ArgumentParser:
    if command is None:
        return parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices[command]
    return parser


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: TextIO | None = None,
    line: str | None = None,
) -> None:
    """The library's own warnings (a torn log line left out) as one ``warning:`` line on stderr;
    any other warning as Python shows it."""
    if category.__module__.startswith("cmr_kb"):
        print(f"warning: {message}", file=sys.stderr)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``cmr-kb``; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command in _WITHOUT_KB and getattr(args, "kb", None) is not None:
        print(f"cmr-kb: --kb: `{args.command}` does not read a knowledge file", file=sys.stderr)
        return EXIT_USER_ERROR
    # Each command's parser names its handler (set_defaults(func=...) in the _add_*_parser
    # functions); a command group without its action has none.
    handler = getattr(args, "func", None)
    if handler is None:
        # A bare `cmr-kb` or `cmr-kb kb` asks what there is: the help, exit 0 (as pip does).
        # argparse's own reaction to a missing subcommand is a usage error, exit 2.
        _subparser(parser, args.command).print_help()
        return 0
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            return handler(args)
    except (KnowledgeFileError, PacketError, InputFormatError) as exc:
        for problem in exc.problems:
            print(str(problem), file=sys.stderr)
        return EXIT_USER_ERROR
    except CmrKbError as exc:
        print(f"cmr-kb: {shorten_quotes(str(exc))}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED
    except OSError as exc:
        # The file system refused: an unreadable file, a symlink loop, a directory where a
        # file is expected, a full disk. The user's to fix, so one located line.
        print(os_error_line(exc), file=sys.stderr)
        return EXIT_USER_ERROR
    except Exception as exc:  # noqa: BLE001 - the last guard: a bug, said in one line
        if getattr(args, "debug", False):
            raise
        print(internal_error_line(exc), file=sys.stderr)
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
