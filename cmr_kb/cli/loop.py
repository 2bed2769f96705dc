"""`run`, `demo`, `campaign` and `tui`: the adaptive loop in time, campaigns of trials, the TUI."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from cmr_kb.cli.common import Commands, kb_option, load_kb, print_json, progress, shipped_names
from cmr_kb.errors import CmrKbError

if TYPE_CHECKING:
    from cmr_kb.loop import Study

__all__ = ["add_parsers"]


def add_parsers(sub: Commands) -> None:
    """The adaptive loop: `run`, `demo`, `campaign`."""
    runp = sub.add(
        "run",
        help="the adaptive loop in time: CMR vs EST vs Fixed on a scenario (the main job; exit 1 when a loop diverged)",
    )
    kb_option(runp)
    runp.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help=f"scenario file or shipped scenario name ({shipped_names('scenarios', 'siso_sequence')}; "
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
    camp = sub.add(
        "campaign",
        help="thousands of trials on Dask: identification accuracy, false alarms, "
        "parameter errors, loop scenarios; resumable",
    )
    kb_option(camp)
    camp.add_argument(
        "spec",
        help=f"campaign file (TOML) or shipped campaign name ({shipped_names('campaigns', 'identification_accuracy')})",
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
    demo = sub.add("demo", help="run the default scenario and print the comparison table")
    kb_option(demo)
    runp.set_defaults(func=_cmd_run)
    demo.set_defaults(func=_cmd_demo)
    camp.set_defaults(func=_cmd_campaign)


def add_tui_parser(sub: Commands) -> None:
    """`tui`: the terminal user interface."""
    tui = sub.add("tui", help="open the terminal user interface")
    kb_option(tui)
    tui.add_argument("--packet", type=Path, default=None, help="packet to load on the Identify screen")
    tui.set_defaults(func=_cmd_tui)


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
    result = study(run_scenario(loaded, names, seed, progress=progress(f"{loaded.name}: packet") if tty else None))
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
        print_json(results_document(result))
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
        print_json(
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

    kb = load_kb(args)
    packet = None
    if args.packet is not None:
        from cmr_kb.measure import load_packet

        packet = load_packet(args.packet)
    run_app(kb, packet)
    return 0
