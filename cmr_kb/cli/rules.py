"""`rules test`, `rules list`, `rules why-not`, `monitor` and `log show`: the rules and their logs."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from cmr_kb.cli.common import Commands, kb_option, load_kb, positive_number, print_json
from cmr_kb.errors import CmrKbError
from cmr_kb.inputs import check_output_path

__all__ = ["add_parsers", "EVENT_TYPES"]

#: Event types ``log show --type`` accepts (``memory``: the monitor's working memory after each packet).
EVENT_TYPES = ("packet", "decision", "identification", "design", "swap", "retune", "memory")


def add_parsers(sub: Commands) -> None:
    """`rules` (test, list, why-not) and `monitor`."""
    # No top-level --kb here: a rule test names its own knowledge file; `list` and `why-not`
    # take their own --kb for a file's [[rules]].
    rules = sub.add("rules", help="the monitoring and decision rules")
    rules_sub = rules.commands("rules_command", "ACTION")
    rtest = rules_sub.add("test", help="run scripted rule tests (TOML); exit 1 when any fails")
    rtest.add_argument("files", nargs="+", type=Path, help="rule-test files")
    rlist = rules_sub.add("list", help="the rules, their salience and because-text")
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
    rwhy = rules_sub.add("why-not", help="why a rule did not fire on a packet of a monitor log")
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

    monitor = sub.add("monitor", help="run the monitor over a sequence of modal packets")
    kb_option(monitor)
    monitor.add_argument("packets", nargs="+", type=Path, help="packet files, in time order")
    monitor.add_argument("--model", required=True, help="the model the controller in use was designed for")
    monitor.add_argument("--period", type=positive_number, default=1.0, help="time between packets [s] (default 1)")
    monitor.add_argument(
        "--sensing",
        choices=("moment-rate", "disp-vel"),
        default="moment-rate",
        help="instrumentation of the controllers the monitor designs",
    )
    monitor.add_argument(
        "--astar-fallback",
        action="store_true",
        help="when best-first finds no model within epsilon, continue with A* (logged as fallback)",
    )
    monitor.add_argument("--log", type=Path, default=None, metavar="FILE", help="append events to a JSON-lines log")
    monitor.add_argument("--json", action="store_true", help="print the decisions as JSON")
    rtest.set_defaults(func=_cmd_rules_test)
    rlist.set_defaults(func=_cmd_rules_list)
    rwhy.set_defaults(func=_cmd_rules_why_not)
    monitor.set_defaults(func=_cmd_monitor)


def add_log_parsers(sub: Commands) -> None:
    """`log show`: event logs."""
    logp = sub.add("log", help="event logs")
    log_sub = logp.commands("log_command", "ACTION")
    show = log_sub.add("show", help="print an event log readably")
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
        print_json(rows)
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
        print_json(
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

    kb = load_kb(args)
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
        monitor = Monitor(
            kb, args.model, design_options={"sensing": args.sensing}, log=log, astar_fallback=args.astar_fallback
        )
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
        print_json(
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
