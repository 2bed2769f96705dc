"""Hostile input for every command: mutations of valid files, run through ``cmr_kb.cli.main``.

Used by ``tests/test_hostile_input.py`` (a bounded number of cases per run) and by
``benchmarks/fuzz.py`` (thousands).  A case is one command line with one mutated
input file; its outcome is

- ``ok``: exit 0;
- ``refused``: exit 1 or 2 with a message and no traceback (a failing rule test
  exits 1 with its report on stdout);
- ``silent``: a non-zero exit with no message at all;
- ``warning``: a Python warning reached the user;
- ``traceback``: an exception escaped the command;
- ``hang``: the command ran past the time limit;
- ``clobbered``: a file that is not the command's own (the target of a symbolic link
  planted at its output, backup or temporary names) was changed.

Only the last five are defects.

Besides mutated files, the classes of hostile set-ups: symbolic links planted at every
name a command writes (output, ``.bak``, the temporaries' old predictable names),
rule expressions that overflow a double, NPZ members whose header claims a huge shape,
and monitor periods whose packet times are not finite.
"""

from __future__ import annotations

import contextlib
import io
import json
import random
import signal
import sys
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFECTS = ("silent", "warning", "traceback", "hang", "clobbered")

_SPECIAL_NUMBERS = [
    "0",
    "-1",
    "1e309",
    "-1e309",
    "nan",
    "inf",
    "-inf",
    "1e-320",
    "1e300",
    "-0.0",
    "9" * 400,
    "1e9",
    "0.5",
    "[]",
    '"x"',
    "[1, [2]]",
    "{}",
    "true",
]


class _Timeout(Exception):
    """A case ran past its CPU-time limit."""


@dataclass
class Case:
    """One command line; ``{input}`` and ``{out}`` stand for the mutated file and an output path."""

    command: str
    argv: list[str]
    seed_file: str
    suffix: str
    mutation: str = ""
    data: bytes = b""
    #: Plant symbolic links at the names the command writes, each to a victim file that must
    #: come out unchanged.
    symlinks: bool = False


@dataclass
class Outcome:
    case: Case
    kind: str
    exit_code: int | None
    stderr: str = ""
    detail: str = ""
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return {
            "command": self.case.command,
            "argv": self.case.argv,
            "mutation": self.case.mutation,
            "seed_file": self.case.seed_file,
            "kind": self.kind,
            "exit_code": self.exit_code,
            "stderr": self.stderr[-400:],
            "detail": self.detail[-2000:],
            "seconds": self.seconds,
        }


# -- mutations of text files ---------------------------------------------------------------
def _text_mutations(text: str, rng: random.Random) -> tuple[str, str]:
    lines = text.splitlines(keepends=True)
    choice = rng.randrange(9)
    if choice == 0 and lines:  # a number replaced by a hostile one
        import re

        numbers = list(re.finditer(r"(?<![\w.])-?\d+(\.\d+)?(e-?\d+)?(?![\w.])", text))
        if numbers:
            m = rng.choice(numbers)
            new = rng.choice(_SPECIAL_NUMBERS)
            return text[: m.start()] + new + text[m.end() :], f"number {m.group()} -> {new[:20]}"
    if choice == 1 and lines:
        i = rng.randrange(len(lines))
        return "".join(lines[:i] + lines[i + 1 :]), f"delete line {i + 1}"
    if choice == 2 and lines:
        i = rng.randrange(len(lines))
        return "".join(lines[: i + 1] + lines[i:]), f"duplicate line {i + 1}"
    if choice == 3:
        n = rng.randrange(len(text) + 1)
        return text[:n], f"truncate at {n}"
    if choice == 4:
        depth = rng.choice([50, 1000, 5000])
        i = rng.randrange(len(lines) + 1)
        nested = "deep = " + "[" * depth + "1" + "]" * depth + "\n"
        return "".join(lines[:i] + [nested] + lines[i:]), f"nesting {depth} at line {i + 1}"
    if choice == 5 and lines:  # a value's type swapped
        i = rng.randrange(len(lines))
        if "=" in lines[i]:
            key = lines[i].split("=", 1)[0]
            new = rng.choice(['"text"', "[1, 2]", "{a = 1}", "[]", "true", "[[1], [2, 3]]"])
            return "".join(lines[:i] + [f"{key}= {new}\n"] + lines[i + 1 :]), f"line {i + 1} value -> {new}"
    if choice == 6:
        return "", "empty"
    if choice == 7 and lines:
        i = rng.randrange(len(lines))
        return "".join(lines[:i] + ["\x00\udcff garbage ]]\n"] + lines[i:]), f"garbage at line {i + 1}"
    raw = bytearray(text.encode("utf-8", "surrogateescape"))
    if raw:
        for _ in range(rng.randrange(1, 4)):
            raw[rng.randrange(len(raw))] = rng.randrange(256)
    return raw.decode("utf-8", "surrogateescape"), "byte flips"


def mutate_text(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    text, what = _text_mutations(data.decode("utf-8"), rng)
    return text.encode("utf-8", "surrogateescape"), what


def mutate_npz(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    key = rng.choice(sorted(arrays))
    value = arrays[key]
    choice = rng.randrange(8)
    if choice == 0:
        del arrays[key]
        what = f"drop {key}"
    elif choice == 1:
        arrays[key] = np.array("text")
        what = f"{key} -> string"
    elif choice == 2:
        arrays[key] = np.atleast_2d(value).repeat(2, axis=0)
        what = f"{key} -> 2-D"
    elif choice == 3:
        arrays[key] = np.array(1.0) if value.ndim else np.array([1.0, 2.0])
        what = f"{key} scalar/array swap"
    elif choice == 4 and value.dtype.kind in "fc":
        bad = value.astype(complex) if value.dtype.kind == "f" else value.real.copy()
        what = f"{key} -> {bad.dtype}"
        arrays[key] = bad
    elif choice == 5 and value.dtype.kind == "f" and value.size:
        bad = value.copy()
        bad.flat[rng.randrange(bad.size)] = rng.choice([np.nan, np.inf, -1.0, 0.0, 1e300])
        arrays[key] = bad
        what = f"{key} one value non-finite/zero/huge"
    elif choice == 6 and value.ndim and value.size > 1:
        arrays[key] = value[: value.shape[0] // 2]
        what = f"{key} truncated"
    else:
        arrays[key] = np.array([], dtype=value.dtype)
        what = f"{key} empty"
    out = io.BytesIO()
    np.savez(out, **arrays)
    return out.getvalue(), what


def huge_npz_member(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """An NPZ with a member (one it uses, or an unknown one) whose header claims a huge shape
    over a few bytes of data: read before the header is checked, it is a MemoryError."""
    import zipfile

    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    shape = rng.choice([(10**12,), (2**31, 2**31), (250_000_000,), (7, 10**9)])
    key = rng.choice(sorted(arrays) + ["unused_member"])
    arrays.pop(key, None)
    out = io.BytesIO()
    np.savez(out, **arrays)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": shape})
    with zipfile.ZipFile(out, "a") as z:
        z.writestr(key + ".npy", header.getvalue() + b"\0" * 64)
    return out.getvalue(), f"{key} header claims shape {shape}"


#: Rule conditions a double cannot compute: constants beyond its range, products that overflow.
_OVERFLOWING_CONDITIONS = [
    "Packet.h * 1" + "0" * 400 + " > 1",
    "Packet.h > 1e999",
    "Packet.h * 1e308 * 1e308 > 1",
    "Packet.h / 0 > 1",
    "abs(Packet.h - 1e308) * 1e308 > -1e308",
    "Packet.h * -1" + "0" * 320 + " < 0",
    "Tracker.suspect * 1e308 * 10 > 1",
]


def overflowing_rule(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """A knowledge file with a [[rules]] table whose condition overflows a double."""
    condition = rng.choice(_OVERFLOWING_CONDITIONS)
    block = (
        '\n[[rules]]\nname = "overflowing"\nbecause = "fuzz"\naction = "alarm"\nmessage = "m"\n'
        f'when = ["{condition}"]\n'
    )
    return data + block.encode("utf-8"), f"rule when {condition[:40]}"


def mutate_bytes(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """UFF and other formats: text mutations where the file is text, else byte flips."""
    try:
        data.decode("utf-8")
    except UnicodeDecodeError:
        raw = bytearray(data)
        raw[rng.randrange(len(raw))] = rng.randrange(256)
        return bytes(raw), "byte flip"
    return mutate_text(data, rng)


# -- seed inputs ----------------------------------------------------------------------------
@dataclass
class Seeds:
    """Valid inputs to mutate, made once in ``folder`` from the project's own files and commands."""

    folder: Path
    files: dict[str, bytes] = field(default_factory=dict)

    def add(self, name: str, data: bytes) -> None:
        self.files[name] = data


def make_seeds(folder: Path) -> Seeds:
    from cmr_kb.cli import main

    folder.mkdir(parents=True, exist_ok=True)
    seeds = Seeds(folder)
    seeds.add("beams.toml", (ROOT / "knowledge" / "beams.toml").read_bytes())
    for path in sorted((ROOT / "examples").glob("*")):
        if path.suffix in (".toml", ".json"):
            seeds.add(path.name, path.read_bytes())
    for path in sorted((ROOT / "tests" / "rules").glob("*.toml")):
        seeds.add("rule_" + path.name, path.read_bytes())
    sim = folder / "sim.npz"
    quiet = io.StringIO()
    with contextlib.redirect_stdout(quiet), contextlib.redirect_stderr(quiet):
        assert main(["simulate", "ClMass", "--duration", "20", "--noise", "0.02", "-o", str(sim)]) == 0
        assert main(["simulate", "ClMass", "--duration", "20", "-o", str(folder / "sim.csv")]) == 0
        assert main(["simulate", "ClMass", "--duration", "20", "-o", str(folder / "sim.uff")]) == 0
        assert main(["frf", str(sim), "-o", str(folder / "frf.npz")]) == 0
        assert main(["modal", str(folder / "frf.npz"), "-o", str(folder / "packet.uff")]) == 0
        assert (
            main(
                [
                    "monitor",
                    str(ROOT / "examples" / "clmass_packet.toml"),
                    "--model",
                    "ClMass",
                    "--log",
                    str(folder / "events.jsonl"),
                ]
            )
            == 0
        )
        ident = folder / "ident.json"
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            assert main(["identify", str(ROOT / "examples" / "clmass_packet.toml"), "--json"]) == 0
        ident.write_text(buf.getvalue())
    for name in ("sim.npz", "sim.csv", "sim.uff", "frf.npz", "packet.uff", "events.jsonl", "ident.json"):
        seeds.add(name, (folder / name).read_bytes())
    return seeds


# -- the cases ------------------------------------------------------------------------------
#: command, argv template, seed files, output suffix
TEMPLATES: list[tuple[str, list[str], list[str], str]] = [
    ("kb check", ["kb", "check", "{input}"], ["beams.toml"], ""),
    ("kb tree", ["--kb", "{input}", "kb", "tree"], ["beams.toml"], ""),
    ("identify", ["identify", "{input}"], ["clmass_packet.toml", "supported_packet.json", "packet.uff"], ""),
    ("identify data", ["identify", "{input}"], ["sim.npz", "sim.csv", "frf.npz"], ""),
    ("modal", ["modal", "{input}", "-o", "{out}"], ["frf.npz", "sim.csv", "sim.uff"], ".toml"),
    ("frf", ["frf", "{input}", "-o", "{out}"], ["sim.npz", "sim.uff"], ".npz"),
    (
        "simulate",
        ["simulate", "{input}", "--duration", "5", "-o", "{out}"],
        ["plant_clmass.toml", "plant_moment_rate.toml"],
        ".npz",
    ),
    ("design", ["design", "{input}"], ["ident.json"], ""),
    ("monitor", ["monitor", "{input}", "--model", "ClFree"], ["clmass_packet.toml", "supported_packet.json"], ""),
    (
        "rules test",
        ["rules", "test", "{input}"],
        ["rule_healthy.toml", "rule_persistence.toml", "rule_identification.toml"],
        "",
    ),
    ("log show", ["log", "show", "{input}"], ["events.jsonl"], ""),
    # The set-up classes (see `cases`): these commands' inputs are not mutated, their set-up is.
    ("kb set symlinked", ["kb", "set", "ClSprg", "right_k=401", "--kb", "{input}"], ["beams.toml"], ""),
    ("simulate symlinked", ["simulate", "ClMass", "--duration", "2", "-o", "{out}"], ["beams.toml"], ".npz"),
    (
        "monitor log symlinked",
        ["monitor", str(ROOT / "examples" / "clmass_packet.toml"), "--model", "ClMass", "--log", "{out}"],
        ["events.jsonl"],
        ".jsonl",
    ),
    (
        "rules overflow",
        [
            "--kb",
            "{input}",
            "monitor",
            str(ROOT / "examples" / "clmass_packet.toml"),
            str(ROOT / "examples" / "clmass_packet.toml"),
            "--model",
            "ClMass",
        ],
        ["beams.toml"],
        "",
    ),
    ("npz huge shape", ["frf", "{input}", "-o", "{out}"], ["sim.npz"], ".npz"),
    (
        "monitor time",
        [
            "monitor",
            str(ROOT / "examples" / "clmass_packet.toml"),
            str(ROOT / "examples" / "clmass_packet.toml"),
            "--model",
            "ClMass",
            "--period",
            "{period}",
        ],
        ["clmass_packet.toml"],
        "",
    ),
]

#: Periods of `monitor --period` whose packet times are not finite, or nearly so.
_PERIODS = ["1e308", "1e-320", "inf", "nan", "-1", "0", "1e300", "9" * 400, "5e-324"]


def cases(seeds: Seeds, count: int, seed: int = 0) -> Iterator[Case]:
    """``count`` cases, cycling over the templates, each with one mutation."""
    rng = random.Random(seed)
    for i in range(count):
        command, argv, files, out_suffix = TEMPLATES[i % len(TEMPLATES)]
        seed_file = rng.choice(files)
        data = seeds.files[seed_file]
        suffix = Path(seed_file).suffix
        mutate: Callable[[bytes, random.Random], tuple[bytes, str]]
        mutate = mutate_npz if suffix == ".npz" else mutate_bytes
        if command.endswith("symlinked"):
            yield Case(command, argv, seed_file, suffix, "symbolic links at the written names", data, symlinks=True)
            continue
        if command == "rules overflow":
            mutate = overflowing_rule
        elif command == "npz huge shape":
            mutate = huge_npz_member
        elif command == "monitor time":
            period = rng.choice(_PERIODS)
            yield Case(
                command,
                [a.replace("{period}", period) for a in argv],
                seed_file,
                suffix,
                f"--period {period[:20]}",
                data,
            )
            continue
        new, what = mutate(data, rng)
        yield Case(command, argv, seed_file, suffix, what, new)


def run_case(case: Case, folder: Path, limit_s: float = 30.0) -> Outcome:
    """Write the case's input, run the command in this process, classify what happened."""
    import time
    import traceback

    from cmr_kb.cli import main

    for old in folder.iterdir():  # the last case's outputs and links
        if old.is_symlink() or old.is_file():
            old.unlink()
    path = folder / f"input{case.suffix}"
    path.write_bytes(case.data)
    argv = [a.replace("{input}", str(path)) for a in case.argv]
    out_suffix = next((t[3] for t in TEMPLATES if t[0] == case.command), "")
    out = folder / f"out{out_suffix}"
    argv = [a.replace("{out}", str(out)) for a in argv]
    victims = _plant_symlinks(folder, path, out) if case.symlinks else {}
    stdout, stderr = io.StringIO(), io.StringIO()

    def alarm(signum, frame):
        raise _Timeout()

    # CPU time, not wall time: the machine is shared, and a busy neighbour is not a hang.
    previous = signal.signal(signal.SIGPROF, alarm)
    signal.setitimer(signal.ITIMER_PROF, limit_s)
    t0 = time.process_time()
    try:
        with (
            warnings.catch_warnings(record=True) as caught,
            contextlib.redirect_stdout(stdout),
            contextlib.redirect_stderr(stderr),
        ):
            warnings.simplefilter("always")
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse
                code = exc.code if isinstance(exc.code, int) else 2
    except _Timeout:
        return Outcome(case, "hang", None, stderr.getvalue(), f"over {limit_s} s of CPU", limit_s)
    except BaseException as exc:  # noqa: BLE001 - the point is to catch what escapes
        return Outcome(
            case,
            "traceback",
            None,
            stderr.getvalue(),
            "".join(traceback.format_exception(exc)),
            time.process_time() - t0,
        )
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.signal(signal.SIGPROF, previous)
    seconds = time.process_time() - t0
    err = stderr.getvalue()
    changed = [str(v) for v, data in victims.items() if not v.exists() or v.read_bytes() != data]
    if changed:
        return Outcome(case, "clobbered", code, err, f"changed through a link: {', '.join(changed)}", seconds)
    if caught:
        return Outcome(
            case, "warning", code, err, "; ".join(f"{w.category.__name__}: {w.message}" for w in caught), seconds
        )
    if code == 0:
        return Outcome(case, "ok", code, err, "", seconds)
    if not err.strip() and not stdout.getvalue().strip():
        return Outcome(case, "silent", code, err, "", seconds)
    if "Traceback" in err or "internal error, a bug" in err:
        # The CLI's last guard turns an unexpected exception into one line: still a defect.
        return Outcome(case, "traceback", code, err, err, seconds)
    return Outcome(case, "refused", code, err, "", seconds)


def _plant_symlinks(folder: Path, path: Path, out: Path) -> dict[Path, bytes]:
    """Symbolic links at the names a command may write beside its input and output, each to a
    victim file of its own; returns the victims and their content."""
    import os

    victims: dict[Path, bytes] = {}
    names = [out, out.with_name(out.name + ".bak"), path.with_name(path.name + ".bak")]
    # The temporaries' names as they once were (NAME.PID.tmp) and as a guess at the random part.
    for target in (out, path, path.with_name(path.name + ".bak")):
        names += [
            target.with_name(f".{target.name}.{os.getpid()}.tmp"),
            target.with_name(f".{target.name}.{os.getpid()}.00000000.tmp"),
        ]
    for i, name in enumerate(names):
        victim = folder.parent / f"victim{i}"
        data = f"victim {i}: not the command's file\n".encode()
        victim.write_bytes(data)
        name.symlink_to(victim)
        victims[victim] = data
    return victims


def campaign(count: int, seed: int = 0, limit_s: float = 30.0) -> list[Outcome]:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        seeds = make_seeds(folder / "seeds")
        work = folder / "work"
        work.mkdir()
        return [run_case(c, work, limit_s) for c in cases(seeds, count, seed)]


def summary(outcomes: list[Outcome]) -> dict:
    by_command: dict[str, dict[str, int]] = {}
    for o in outcomes:
        by_command.setdefault(o.case.command, {}).setdefault(o.kind, 0)
        by_command[o.case.command][o.kind] += 1
    kinds = {k: sum(o.kind == k for o in outcomes) for k in ("ok", "refused", *DEFECTS)}
    return {
        "cases": len(outcomes),
        "outcomes": kinds,
        "by_command": by_command,
        "defects": [o.to_dict() for o in outcomes if o.kind in DEFECTS],
    }


if __name__ == "__main__":  # pragma: no cover - use benchmarks/fuzz.py
    print(json.dumps(summary(campaign(int(sys.argv[1]) if len(sys.argv) > 1 else 50)), indent=2))
