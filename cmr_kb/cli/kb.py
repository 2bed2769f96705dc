"""`kb check`, `kb tree`, `kb show`, `kb order`, `kb lint` and `modes`: the knowledge file and its models."""

from __future__ import annotations

import argparse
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
    valid = f"{path}: valid: {len(kb)} frames, {net.models_in_space} models, {net.depth} levels"
    if not args.deep:
        print(valid)
        return 0
    from cmr_kb.identify.robustness import bounds_text, parameter_error_bounds

    tables = {
        "shapes": parameter_error_bounds(kb, max_delta=0.9, step=0.01),
        "frequencies_only": parameter_error_bounds(kb, max_delta=0.9, step=0.01, shapes=False),
    }
    if args.json:
        print_json({"file": str(path), "slot": "EI", **{k: [r.to_dict() for r in v] for k, v in tables.items()}})
        return 0
    print(valid)
    print(bounds_text(tables["shapes"], tables["frequencies_only"]))
    return 0


def _cmd_kb_lint(args: argparse.Namespace) -> int:
    from cmr_kb.identify.lint import lint_knowledge

    report = lint_knowledge(load_kb(args))
    if args.json:
        print_json(report.to_dict())
    else:
        print(report.text())
    return 1 if report.errors else 0


def _cmd_kb_tree(args: argparse.Namespace) -> int:
    from cmr_kb.kb import DiscriminationNet

    net = DiscriminationNet.from_knowledge(load_kb(args))
    if args.json:
        print_json(net.to_dict())
    else:
        print(net.text())
    return 0


def _cmd_kb_show(args: argparse.Namespace) -> int:
    from cmr_kb.structures.describe import describe_frame, frame_text

    data = describe_frame(load_kb(args), args.name)
    if args.json:
        print_json(data)
    else:
        print(frame_text(data))
    return 0


def _cmd_kb_order(args: argparse.Namespace) -> int:
    from cmr_kb.identify import check_ordering

    report = check_ordering(load_kb(args))
    if args.json:
        print_json(report.to_dict())
        return 0
    print(report.text())
    return 0 if report.recovers_every_model else 1


def _cmd_modes(args: argparse.Namespace) -> int:
    from cmr_kb.structures.describe import describe_modes, modes_text

    data = describe_modes(load_kb(args), args.name, args.modes)
    if args.json:
        print_json(data)
    else:
        print(modes_text(data))
    return 0
