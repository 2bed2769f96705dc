"""`kb check`, `kb tree`, `kb show`, `kb order`, `kb lint` and `modes`: the knowledge file and its models."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cmr_kb.cli.common import Commands, kb_option, knowledge_path, load_kb, print_json, whole_between
from cmr_kb.cli.kb_edit import add_parsers as add_edit_parsers

__all__ = ["add_parsers"]


def add_parsers(sub: Commands) -> None:
    """`kb`: check, tree, show, order, lint and the knowledge-file edits."""
    kb = sub.add("kb", help="inspect and check knowledge files")
    kb_option(kb)
    kb_sub = kb.commands("kb_command", "ACTION")
    check = kb_sub.add("check", help="validate a knowledge file (exit 0 when valid, 2 when not)")
    kb_option(check)
    check.add_argument("path", nargs="?", type=Path, help="file to check (default: --kb)")
    check.add_argument(
        "--deep",
        action="store_true",
        help="also estimate, per model, the EI error delta of Theorem 2 below which best-first "
        "still selects it (with mode shapes, and from frequencies alone)",
    )
    check.add_argument("--json", action="store_true", help="with --deep: print the table as JSON")
    tree = kb_sub.add("tree", help="the discrimination net, with levels of abstraction")
    kb_option(tree)
    tree.add_argument("--json", action="store_true", help="print JSON")
    show = kb_sub.add("show", help="a frame's effective slots and where they come from")
    kb_option(show)
    show.add_argument("name", help="frame name")
    show.add_argument("--json", action="store_true", help="print JSON")
    order = kb_sub.add(
        "order",
        help="the recovery check: best-first search finds every model from its own response "
        "(exit 1 when it misses one)",
    )
    kb_option(order)
    order.add_argument("--json", action="store_true", help="print JSON")
    lint = kb_sub.add(
        "lint", help="lint the model space: ordering, distinct responses, epsilon (exit 1 when any finding is an error)"
    )
    kb_option(lint)
    lint.add_argument("--json", action="store_true", help="print JSON")
    add_edit_parsers(kb_sub)
    check.set_defaults(func=_cmd_kb_check)
    tree.set_defaults(func=_cmd_kb_tree)
    show.set_defaults(func=_cmd_kb_show)
    order.set_defaults(func=_cmd_kb_order)
    lint.set_defaults(func=_cmd_kb_lint)


def add_modes_parser(sub: Commands) -> None:
    """`modes`: a model's natural frequencies and mode shapes."""
    modes = sub.add("modes", help="natural frequencies and mode shapes of a model")
    kb_option(modes)
    modes.add_argument("name", help="frame name")
    modes.add_argument(
        "--modes",
        type=whole_between(1, None, "--modes must be at least 1"),
        default=None,
        metavar="N",
        help="number of modes (default: NM)",
    )
    modes.add_argument("--json", action="store_true", help="print JSON")
    modes.set_defaults(func=_cmd_modes)


def _cmd_kb_check(args: argparse.Namespace) -> int:
    from cmr_kb.kb import DiscriminationNet, load_knowledge

    path = args.path or knowledge_path(args)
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
        print_json({"file": str(path), "slot": "EI", **{k: [r.to_dict() for r in v] for k, v in tables.items()}})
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

    report = lint_knowledge(load_kb(args))
    if args.json:
        print_json(report.to_dict())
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


def _cmd_kb_tree(args: argparse.Namespace) -> int:
    from cmr_kb.kb import DiscriminationNet

    kb = load_kb(args)
    net = DiscriminationNet.from_knowledge(kb)
    data = net.to_dict()
    if args.json:
        print_json(data)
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

    data = describe_frame(load_kb(args), args.name)
    if args.json:
        print_json(data)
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

    report = check_ordering(load_kb(args))
    if args.json:
        print_json(report.to_dict())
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

    data = describe_modes(load_kb(args), args.name, args.modes)
    if args.json:
        print_json(data)
        return 0
    print(
        f"{data['frame']}: {data['elements']} elements"
        + (f", {data['rigid_body_modes']} rigid-body mode(s) not listed" if data["rigid_body_modes"] else "")
    )
    print("sensors_x [m]: " + ", ".join(f"{x:g}" for x in data["sensors_x"]))
    for i, (w, f, shape) in enumerate(zip(data["omega_rad_s"], data["freq_hz"], data["mode_shapes"]), start=1):
        print(f"  mode {i}: {f:10.4f} Hz  {w:10.4f} rad/s   shape: " + " ".join(f"{v:+.4f}" for v in shape))
    return 0
