"""The knowledge-file edits: `kb new`, `kb add`, `kb set`, `kb unset`, `kb rm`, `kb mv`, `kb rename`."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from cmr_kb.cli.common import Commands, kb_option, print_json
from cmr_kb.errors import CmrKbError
from cmr_kb.inputs import check_output_path

if TYPE_CHECKING:
    from cmr_kb.kb.edit import EditResult

__all__ = ["add_parsers"]


def add_parsers(kb_sub: Commands) -> None:
    """The knowledge-file edit commands: new, add, set, unset, rm, mv, rename."""
    new = kb_sub.add("new", help="write a new knowledge file: minimal, or a copy (--from default|FILE)")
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
        parsers[name] = kb_sub.add(
            name, help=f"{text}; validated as a whole file, comments kept, previous version in PATH.bak"
        )
        kb_option(parsers[name])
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
        print_json(result.to_dict())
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
