"""Hostile input: each kind of traceback the fuzz run found, and a bounded fuzz campaign."""

import contextlib
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest

from cmr_kb.cli import main
from tests.conftest import BEAMS, ROOT
from tests.fuzzing import DEFECTS, campaign


def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # argparse refuses option values itself, with exit 2
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def one_located_line(err: str, path) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(str(path)), err
    return lines[0]


@pytest.mark.parametrize(
    "suffix,text",
    [
        (".toml", BEAMS.read_text() + "\ndeep = " + "[" * 5000 + "1" + "]" * 5000 + "\n"),
        (".json", '{"frequencies_hz": ' + "[" * 5000 + "1" + "]" * 5000 + "}"),
    ],
)
def test_deep_nesting_is_refused_not_a_recursion_error(tmp_path, suffix, text):
    path = tmp_path / f"deep{suffix}"
    path.write_text(text)
    code, _, err = run(*(["kb", "check", path] if suffix == ".toml" else ["identify", path]))
    assert code == 2 and "nested too deeply" in one_located_line(err, path)


def test_an_event_log_with_invalid_utf8_or_odd_field_types(tmp_path):
    path = tmp_path / "events.jsonl"
    path.write_bytes(b'{"type": "packet", "seq": 1, "t": 0.0, "h": 1.0, "status": "ok"}\n\xff\xfe\n')
    code, _, err = run("log", "show", path)
    assert code == 2 and one_located_line(err, f"{path}:2").endswith("not UTF-8 text (invalid start byte)")
    path.write_text(
        json.dumps({"type": "identification", "t": 1.0, "model": "ClFree", "J": [1, 2]})
        + "\n"
        + json.dumps({"type": "decision", "t": 2.0, "kind": "swap", "details": "text"})
        + "\n"
    )
    code, out, err = run("log", "show", path)
    assert code == 0 and "J=[1, 2]" in out and "details=text" in out


@pytest.fixture(scope="module")
def measurement(tmp_path_factory):
    folder = tmp_path_factory.mktemp("npz")
    sim = folder / "sim.npz"
    assert run("simulate", "ClMass", "--duration", "10", "-o", sim)[0] == 0
    assert run("frf", sim, "-o", folder / "frf.npz")[0] == 0
    return {name: dict(np.load(folder / name)) for name in ("sim.npz", "frf.npz")}


@pytest.mark.parametrize(
    "name,field,value,fragment",
    [
        ("sim.npz", "excitation_x", np.array([0.4, 0.5]), "'excitation_x' must be one number, not 2"),
        ("sim.npz", "fs", np.array("text"), "'fs' must hold a real number"),
        ("sim.npz", "sensors_x", np.ones((2, 7)), "'sensors_x' must have 0 or 1 dimension(s)"),
        ("sim.npz", "responses", None, "'responses' must hold real numbers, not complex128"),
        ("frf.npz", "f", np.array(3.0), "'f' must have 1 dimension(s)"),
        ("frf.npz", "sensor_kind", np.array([1, 2]), "'sensor_kind' must be one text value"),
        ("frf.npz", "coherence", None, "'coherence' must hold real numbers, not complex128"),
    ],
)
def test_npz_fields_of_the_wrong_type_or_shape(tmp_path, measurement, name, field, value, fragment):
    arrays = dict(measurement[name])
    arrays[field] = arrays[field].astype(complex) if value is None else value
    path = tmp_path / name
    np.savez(path, **arrays)
    code, _, err = run("modal", path, "-o", tmp_path / "p.toml")
    assert code == 2 and fragment in one_located_line(err, path)


def test_a_bounded_fuzz_campaign_finds_no_traceback_hang_or_leaked_warning():
    outcomes = campaign(80, seed=7, limit_s=30)
    defects = [o.to_dict() for o in outcomes if o.kind in DEFECTS]
    assert not defects, json.dumps(defects[:3], indent=1)
    assert sum(o.kind == "refused" for o in outcomes) > len(outcomes) / 3
    # Every class of hostile set-up ran: symbolic links at written names, overflowing rules,
    # huge NPZ headers, packet times that are not finite.
    assert {
        "kb set symlinked",
        "simulate symlinked",
        "monitor log symlinked",
        "rules overflow",
        "npz huge shape",
        "monitor time",
    } <= {o.case.command for o in outcomes}


@pytest.mark.parametrize(
    "argv,fragment",
    [
        (["frf", "{sim}", "-o", "{tmp}/f.npz", "--nperseg", "-5"], "argument --nperseg: must be at least 8 samples"),
        (
            ["simulate", "ClMass", "--seed", "-1", "-o", "{tmp}/x.npz"],
            "argument --seed: must be between 0 and 2^63 - 1",
        ),
        (
            ["simulate", "ClMass", "--duration", "inf", "-o", "{tmp}/x.npz"],
            "argument --duration: must be a positive finite",
        ),
        (["simulate", "ClMass", "--fs", "nan", "-o", "{tmp}/x.npz"], "argument --fs: must be a positive finite"),
        (
            ["simulate", "ClMass", "--set", "sensors_x=0.5", "-o", "{tmp}/x.npz"],
            "slot 'sensors_x': Input should be a valid list",
        ),
        (["simulate", "ClMass", "--set", "EI=-3", "-o", "{tmp}/x.npz"], "slot 'EI': Input should be greater than 0"),
        (["simulate", "ClMass", "--set", "elements=1e9", "-o", "{tmp}/x.npz"], "slot 'elements'"),
        (["simulate", "ClMass", "--fs", "1e12", "-o", "{tmp}/x.npz"], "GiB of memory, above the 4 GiB"),
        (["simulate", "ClMass", "-o", "{tmp}/no/such/x.npz"], "does not exist"),
        (["simulate", "ClMass", "-o", "{tmp}"], "is a directory"),
        (["frf", "{sim}", "-o", "{tmp}/no/f.npz"], "does not exist"),
        (
            ["monitor", str(ROOT / "examples" / "clmass_packet.toml"), "--model", "ClFree", "--log", "{tmp}"],
            "is a directory",
        ),
        (["design", "ClMass", "--export", "{tmp}/no/d.json"], "does not exist"),
    ],
)
def test_options_and_output_paths_are_refused_before_any_work(tmp_path, measurement, argv, fragment):
    sim = tmp_path / "sim.npz"
    np.savez(sim, **measurement["sim.npz"])
    argv = [a.replace("{sim}", str(sim)).replace("{tmp}", str(tmp_path)) for a in argv]
    code, out, err = run(*argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], err
    assert not [p for p in tmp_path.iterdir() if p.name not in ("sim.npz",)]


def test_a_packet_value_whose_square_overflows_is_refused(tmp_path):
    path = tmp_path / "huge.json"
    path.write_text(
        json.dumps({"frequencies_hz": [2.0, 13.0], "mode_shapes": [[1.0, 1e300], [1.0, -1.0]], "sensors_x": [0.5, 1.0]})
    )
    code, _, err = run("identify", path)
    assert code == 2 and "'mode_shapes[0][1]' is 1e+300" in one_located_line(err, path)


def test_the_second_fuzz_run_s_tracebacks(tmp_path):
    """benchmarks/fuzz.py --cases 5000 --seed 1 found these four kinds."""
    # An integer with hundreds of digits in a packet.
    packet = tmp_path / "big.json"
    packet.write_text('{"frequencies_hz": [2.0, ' + "9" * 400 + "]}")
    code, _, err = run("identify", packet)
    assert code == 2 and "too large for a number" in one_located_line(err, packet)
    # A plant file with an empty sensor list.
    plant = tmp_path / "plant.toml"
    plant.write_text(
        (ROOT / "examples" / "plant_clmass.toml")
        .read_text()
        .replace("x = [0.1, 0.25, 0.4, 0.55, 0.7, 0.85, 1.0]", "x = []")
    )
    code, _, err = run("simulate", plant, "-o", tmp_path / "x.npz")
    assert code == 2 and "sensors.x" in err and "at least 1" in err and "Traceback" not in err
    # A rule-test fact whose time is text.
    rule = tmp_path / "rule.toml"
    rule.write_text((ROOT / "tests" / "rules" / "identification.toml").read_text().replace("t = 10.0", 't = "x"', 1))
    code, _, err = run("rules", "test", rule)
    assert code == 2 and ".t must be a number, not 'x'" in one_located_line(err, rule)
    # A mode fitted with zero damping has no bandwidth to resolve.
    from cmr_kb.measure import resolution_warning

    text = resolution_warning(0.1, 2.0, 0.0)  # df [Hz], mode at 2 Hz, zeta = 0
    assert text is not None and text.endswith("damping will be overestimated")


# -- SIGINT during a write, and what SIGKILL leaves behind ---------------------------------------
#: Run in a child process: a hook sends the process a real SIGINT at the moment named by HOOK,
#: then the command runs as `python -m cmr_kb` does.
_INTERRUPTING_CHILD = """
import os, pathlib, signal, sys
hook = sys.argv[1]

def interrupt_then(original):
    def wrapper(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # handled at the next bytecode, inside the write
        return original(*args, **kwargs)
    return wrapper

if hook == "rename":  # every format: the temporary is written in full, the rename not yet made
    os.replace = interrupt_then(os.replace)
else:  # inside pyuff's dataset writer, whose bare `except:` turns the interrupt into an Exception
    import importlib
    module = importlib.import_module("pyuff.datasets.dataset_" + hook)
    module._opt_fields = interrupt_then(module._opt_fields)
from cmr_kb.cli import main
sys.exit(main(sys.argv[2:]))
"""


@pytest.fixture(scope="module")
def written_inputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("inputs")
    assert run("simulate", "ClMass", "--duration", "10", "-o", folder / "sim.npz")[0] == 0
    assert run("frf", folder / "sim.npz", "-o", folder / "frf.npz")[0] == 0
    return folder


@pytest.mark.parametrize(
    "hook,argv",
    [
        ("rename", ["simulate", "ClMass", "--duration", "2", "-o", "{out}.npz"]),
        ("rename", ["simulate", "ClMass", "--duration", "2", "-o", "{out}.csv"]),
        ("rename", ["simulate", "ClMass", "--duration", "2", "-o", "{out}.uff"]),
        ("58", ["simulate", "ClMass", "--duration", "2", "-o", "{out}.uff"]),
        ("58", ["frf", "{in}/sim.npz", "-o", "{out}.uff"]),
        ("rename", ["frf", "{in}/sim.npz", "-o", "{out}.npz"]),
        ("rename", ["modal", "{in}/frf.npz", "-o", "{out}.toml"]),
        ("rename", ["modal", "{in}/frf.npz", "-o", "{out}.json"]),
        ("55", ["modal", "{in}/frf.npz", "-o", "{out}.uff"]),
        ("rename", ["design", "ClMass", "--r", "1", "--export", "{out}.json"]),
        ("rename", ["identify", str(ROOT / "examples" / "clmass_packet.toml"), "--params", "--mck", "{out}.npz"]),
    ],
)
def test_sigint_during_a_write_exits_130_and_leaves_nothing(tmp_path, written_inputs, hook, argv):
    import subprocess
    import sys

    out = tmp_path / "out" / "result"
    out.parent.mkdir()
    argv = [a.replace("{out}", str(out)).replace("{in}", str(written_inputs)) for a in argv]
    proc = subprocess.run(
        [sys.executable, "-c", _INTERRUPTING_CHILD, hook, *argv], cwd=ROOT, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 130, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert list(out.parent.iterdir()) == []  # neither the output nor its temporary


def test_a_temporary_left_by_sigkill_does_not_break_the_next_run(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "x.npz"
    # What a run killed mid-write leaves: its temporary, named after a process that is gone.
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".x.npz.{dead.pid}.0123abcd.tmp.npz"
    stale.write_bytes(b"PK\x03\x04 half a zip")
    # A temporary of a run still going (this process) is not touched.
    live = tmp_path / f".x.npz.{os.getpid()}.89abcdef.tmp.npz"
    live.write_bytes(b"being written")
    code, _, err = run("simulate", "ClMass", "--duration", "2", "-o", out)
    assert code == 0, err
    assert np.load(out)["responses"].shape[0] == 7  # the shipped ClMass has seven sensors
    assert not stale.exists() and live.exists()
    live.unlink()
    assert [p.name for p in tmp_path.iterdir()] == ["x.npz"]


# -- the file system: symlink loops, unreadable files, directories where files belong ---------
def _symlink_loop(folder, name):
    a, b = folder / f"{name}.a", folder / name
    a.symlink_to(b)
    b.symlink_to(a)
    return b


_INPUT_DOORS = [  # command line with {bad} for the input, file suffix, what the message names
    (["kb", "check", "{bad}"], ".toml", "knowledge file"),
    (["--kb", "{bad}", "kb", "tree"], ".toml", "knowledge file"),
    (["identify", "{bad}"], ".toml", "packet file"),
    (["identify", "{bad}"], ".json", "packet file"),
    (["identify", "{bad}"], ".npz", "measurement file"),
    (["identify", "{bad}"], ".uff", "UFF file"),
    (["frf", "{bad}", "-o", "{tmp}/f.npz"], ".npz", "measurement file"),
    (["frf", "{bad}", "-o", "{tmp}/f.npz"], ".csv", "measurement file"),
    (["modal", "{bad}", "-o", "{tmp}/p.toml"], ".uff", "UFF file"),
    (["simulate", "{bad}", "-o", "{tmp}/x.npz"], ".toml", "plant file"),
    (["design", "{bad}"], ".json", "identified-model file"),
    (["monitor", "{bad}", "--model", "ClFree"], ".toml", "packet file"),
    (["rules", "test", "{bad}"], ".toml", "rule test"),
    (["rules", "why-not", "healthy", "--log", "{bad}", "--seq", "0"], ".jsonl", "event log"),
    (["log", "show", "{bad}"], ".jsonl", "event log"),
    (["run", "{bad}"], ".toml", "scenario file"),
]


def _bad_input(tmp_path, kind, suffix):
    if kind == "loop":
        return _symlink_loop(tmp_path, f"loop{suffix}")
    if kind == "directory":
        path = tmp_path / f"folder{suffix}"
        path.mkdir()
        return path
    path = tmp_path / f"locked{suffix}"
    path.write_text("x = 1\n")
    path.chmod(0)
    return path


@pytest.mark.parametrize("kind", ["loop", "directory", "unreadable"])
@pytest.mark.parametrize("argv,suffix,what", _INPUT_DOORS, ids=[" ".join(d[0][:2]) + d[1] for d in _INPUT_DOORS])
def test_a_bad_input_file_is_one_located_line(tmp_path, monkeypatch, kind, argv, suffix, what):
    bad = _bad_input(tmp_path, kind, suffix)
    if kind == "unreadable" and os.geteuid() == 0:
        # root reads a chmod-000 file anyway: simulate the refusal the file system gives a user.
        real_open = open

        def refusing_open(file, *args, **kwargs):
            if os.fspath(file) == str(bad):
                raise PermissionError(13, "Permission denied", str(bad))
            return real_open(file, *args, **kwargs)

        import builtins
        import io as io_module

        monkeypatch.setattr(builtins, "open", refusing_open)
        monkeypatch.setattr(io_module, "open", refusing_open)
    code, _, err = run(*[a.replace("{bad}", str(bad)).replace("{tmp}", str(tmp_path)) for a in argv])
    line = one_located_line(err if not err.startswith("cmr-kb: ") else err[len("cmr-kb: ") :], bad)
    assert code == 2
    expected = {"loop": "symbolic link loop", "directory": "is a directory", "unreadable": "permission denied"}[kind]
    assert expected in line.lower(), line


_OUTPUT_DOORS = [
    ["simulate", "ClMass", "--duration", "2", "-o", "{bad}.npz"],
    ["frf", "{sim}", "-o", "{bad}.npz"],
    ["modal", "{frf}", "-o", "{bad}.toml"],
    ["modal", "{frf}", "-o", "{tmp}/p.toml", "--plot", "{bad}.png"],
    ["identify", str(ROOT / "examples" / "clmass_packet.toml"), "--params", "--mck", "{bad}.npz"],
    ["design", "ClMass", "--export", "{bad}.json"],
    ["design", "ClMass", "--plot", "{bad}.png"],
    ["monitor", str(ROOT / "examples" / "clmass_packet.toml"), "--model", "ClFree", "--log", "{bad}.jsonl"],
    ["run", "--report", "{bad}"],
    ["kb", "new", "{bad}.toml"],
]


@pytest.mark.parametrize("kind", ["loop", "directory", "unwritable folder"])
@pytest.mark.parametrize("argv", _OUTPUT_DOORS, ids=[" ".join(a[:1] + [a[-2]]) for a in _OUTPUT_DOORS])
def test_a_bad_output_path_is_refused_before_any_work(tmp_path, monkeypatch, written_inputs, kind, argv):
    suffix = argv[argv.index(next(a for a in argv if a.startswith("{bad}")))].replace("{bad}", "")
    if kind == "loop":
        bad = _symlink_loop(tmp_path, "out" + suffix)
    elif kind == "directory":
        bad = tmp_path / ("out" + suffix)
        if argv[-2] == "--report":  # a report is a folder: a file is what does not belong there
            bad.write_text("a file\n")
        else:
            bad.mkdir()
    else:
        folder = tmp_path / "locked"
        folder.mkdir()
        bad = folder / ("out" + suffix)
        real_access = os.access
        monkeypatch.setattr(
            os, "access", lambda p, mode, **kw: False if Path(p) == folder else real_access(p, mode, **kw)
        )
        if os.geteuid() != 0:
            folder.chmod(0o500)
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = [
        a.replace("{bad}" + suffix, str(bad))
        .replace("{bad}", str(bad))
        .replace("{tmp}", str(tmp_path))
        .replace("{sim}", str(written_inputs / "sim.npz"))
        .replace("{frf}", str(written_inputs / "frf.npz"))
        for a in argv
    ]
    code, out, err = run(*argv)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


# -- rule tests: a golden file that is not UTF-8, a fact type given as a list -----------------
def test_a_rule_test_golden_file_that_is_not_utf8_is_located(tmp_path):
    rule = tmp_path / "rule.toml"
    rule.write_text(
        (ROOT / "tests" / "rules" / "healthy.toml").read_text().replace("[expect]", '[expect]\ngolden = "trace.json"')
    )
    golden = tmp_path / "trace.json"
    golden.write_bytes(b'{"fired": ["healthy"],\n "decisions": ["\xe9"]}\n')  # Latin-1, not UTF-8
    code, out, err = run("rules", "test", rule)
    assert code == 2 and "not UTF-8 text (invalid continuation byte)" in one_located_line(err, golden)
    golden.unlink()
    golden.mkdir()
    code, out, err = run("rules", "test", rule)
    assert code == 2 and "is a directory, not a golden trace" in one_located_line(err, golden)


@pytest.mark.parametrize("fact_type", ['["Tracker"]', "{kind = 1}", "7"])
def test_a_rule_test_fact_type_that_is_not_a_name_is_located(tmp_path, fact_type):
    rule = tmp_path / "rule.toml"
    text = (ROOT / "tests" / "rules" / "identification.toml").read_text()
    assert 'type = "Identification"' in text
    rule.write_text(text.replace('type = "Identification"', f"type = {fact_type}", 1))
    code, _, err = run("rules", "test", rule)
    line = one_located_line(err, f"{rule}:2")  # the first [[facts]] table
    assert code == 2 and "facts[0]: type must be one of Settings, Tracker" in line


# -- identify on a packet with fewer modes than NM ------------------------------------------
def test_fewer_modes_than_nm_every_search_gives_the_least_j_on_the_modes_present(beams_kb):
    """Reference: the brute-force minimum of J over all 12 models (exhaustive search)."""
    from cmr_kb.identify import identify_model
    from cmr_kb.kb import DiscriminationNet
    from cmr_kb.modal import ModalPacket
    from cmr_kb.structures import modal_response, spec_for_frame

    net = DiscriminationNet.from_knowledge(beams_kb)
    nm = beams_kb.header.modes
    assert nm == 4
    checked = 0
    for frame in beams_kb.candidates():
        spec = spec_for_frame(beams_kb, frame)
        r = modal_response(spec, nm)
        noisy = ModalPacket.from_response(r.omega, r.shapes, spec.sensors_x).with_noise(0.1, np.random.default_rng(3))
        for n in range(1, nm):
            packet = ModalPacket.from_response(noisy.omega[:n], noisy.shapes[:n], noisy.sensors_x)
            results = {s: identify_model(beams_kb, packet, s, net=net) for s in ("best-first", "astar", "exhaustive")}
            least = min(results["exhaustive"].trace[0].queue, key=lambda q: q.J)
            for search, result in results.items():
                assert result.weak and result.modes_used == n, search
                assert result.J == pytest.approx(least.J, abs=1e-12), (frame, n, search, result.model, least.model)
            checked += 1
    assert checked == 36


def test_a_full_packet_is_not_weak_and_best_first_keeps_its_own_search(beams_kb):
    from cmr_kb.identify import identify_model
    from cmr_kb.measure import load_packet

    result = identify_model(beams_kb, load_packet(ROOT / "examples" / "clmass_packet.toml"), "best-first")
    assert not result.weak and result.modes_used == 4
    assert result.trace[0].action.startswith("expand") and result.model == "ClMass"


def test_identify_on_one_mode_warns_and_says_weak(tmp_path):
    packet = tmp_path / "one.json"
    packet.write_text(json.dumps({"frequencies_hz": [2.09151347436091]}))
    outputs = {}
    for search in ("best-first", "astar", "exhaustive"):
        code, out, err = run("identify", packet, "--search", search)
        assert code == 0
        assert "warning: 1 mode(s), fewer than the 4 J compares" in err
        assert "WEAK match: J on 1 of the 4 modes" in out.splitlines()[-2]
        outputs[search] = out.splitlines()[-2]
    assert len(set(outputs.values())) == 1, outputs
    code, out, _ = run("identify", packet, "--json")
    data = json.loads(out)
    assert data["weak"] is True and data["modes_used"] == 1 and data["warnings"]


# -- section 2: every problem of a file, inputs quoted short, internal errors one line ------
def test_every_problem_of_a_knowledge_file_is_reported_in_one_run(tmp_path, beams_text):
    path = tmp_path / "two.toml"
    assert 'is_a = "ClFree"' in beams_text and "\nEI = 7.875" in beams_text
    path.write_text(
        beams_text.replace('is_a = "ClFree"', 'is_a = "ClFre"', 1).replace("\nEI = 7.875", "\nEJ = 7.875", 1)
    )
    code, _, err = run("kb", "check", path)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 2, err
    assert "unknown slot 'EJ'" in lines[0] and "is_a names unknown frame 'ClFre' (did you mean 'ClFree'?)" in lines[1]
    assert all(line.startswith(f"{path}:") for line in lines)


def test_every_problem_of_a_plant_file_and_a_rule_test_is_reported(tmp_path):
    plant = tmp_path / "plant.toml"
    text = (ROOT / "examples" / "plant_clmass.toml").read_text()
    plant.write_text(text.replace("EI = 8.3475 ", "EI = -8.3475").replace("tip_mass = 0.05 ", "tip_mass = -0.05"))
    code, _, err = run("simulate", plant, "-o", tmp_path / "x.npz")
    lines = err.strip().splitlines()
    assert code == 2 and [line.split(": overrides: slot ")[1].split("'")[1] for line in lines] == ["EI", "tip_mass"]
    plant.write_text(
        text.replace('kind = "acceleration"', 'kind = "acceleration"\nbogus = 1').replace(
            "damping_ratio = 0.01", 'damping_ratio = "x"'
        )
    )
    code, _, err = run("simulate", plant, "-o", tmp_path / "x.npz")
    assert code == 2 and len(err.strip().splitlines()) == 2 and "'sensors.bogus'" in err and "'damping_ratio'" in err
    rule = tmp_path / "rule.toml"
    rule.write_text(
        (ROOT / "tests" / "rules" / "healthy.toml")
        .read_text()
        .replace('not_fired = ["count_beyond_tolerance"]', 'not_fired = ["no_such_rule"]')
        .replace("h = 0.5", "t = 1.0")
    )
    code, _, err = run("rules", "test", rule)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 2, err
    assert "unknown rule 'no_such_rule'" in lines[0] and "packets[0]: a rules-mode packet needs h" in lines[1]


def test_a_huge_input_is_quoted_at_most_about_80_characters(tmp_path, beams_text):
    name = "Q" * 100_000
    code, _, err = run("modes", name)
    assert code == 2 and len(err) < 200 and "(100000 characters)" in err, err[:300]
    path = tmp_path / "long.toml"
    path.write_text(beams_text.replace('is_a = "ClFree"', f'is_a = "{name}"', 1))
    code, _, err = run("kb", "check", path)
    line = one_located_line(err, path)
    assert code == 2 and len(line) < len(str(path)) + 200 and "(100000 characters)" in line


def test_an_internal_error_is_one_line_saying_it_is_a_bug(monkeypatch):
    import cmr_kb.cli as cli
    import cmr_kb.cli.rules as rules_commands

    def broken(args):
        return 1 / 0

    # build_parser names each handler by its module global when main() builds the parser.
    monkeypatch.setattr(rules_commands, "_cmd_rules_list", broken)
    code, out, err = run("rules", "list")
    assert code == cli.EXIT_INTERNAL_ERROR == 70 and out == ""
    assert err.strip() == (
        "cmr-kb: internal error, a bug in cmr-kb and not in your input: ZeroDivisionError: "
        "division by zero (rerun as `cmr-kb --debug ...` for the traceback)"
    )
    with pytest.raises(ZeroDivisionError):
        main(["--debug", "rules", "list"])


# -- section 3: physically impossible input, refused whichever door it comes by --------------
def _set_key(text: str, header: str, key: str, value: str) -> str:
    """``key = value`` in the TOML table that starts at ``header`` (replaced, or added)."""
    import re

    start = text.index(header) + len(header)
    end = text.find("\n[", start)
    end = len(text) if end < 0 else end
    table = text[start:end]
    line = re.compile(rf"^{re.escape(key)}\s*=.*$", re.M)
    table = line.sub(f"{key} = {value}", table, count=1) if line.search(table) else f"\n{key} = {value}" + table
    return text[:start] + table + text[end:]


#: slot, value, what the message says; the modal rows pass every slot check and are caught by
#: the eigen-solution (tip_mass = 1e9 on a 0.4 kg cantilever: a rigid-body mode that a clamped
#: beam cannot have; rhoA = 1e-300: omega^2 ~ EI / rhoA overflows; EI = 1e-30: f1 ~ 1e-15 Hz).
_IMPOSSIBLE = [
    ("EI", "-1", "EI"),
    ("EI", "0", "EI"),
    ("rhoA", "0", "rhoA"),
    ("length", "0", "length"),
    ("tip_mass", "-0.1", "tip_mass"),
    ("left_k", "-5", "left_k"),
    ("elements", "2.5", "elements"),
    ("damping_ratio", "1.0", "damping_ratio"),
    ("damping_ratio", "-0.1", "damping_ratio"),
    ("excitation_x", "0.0", "the response is zero"),
    ("sensors_x", "[0.0]", "every response is zero"),
    ("supports", "[0.5, 0.5]", "given twice"),
    ("supports", "[0.0]", "duplicates the clamped left end"),
    ("sensors_x", "[0.5, 2.0]", "outside the beam"),
    ("tip_mass", "1e9", "lost its accuracy"),
    ("rhoA", "1e-300", "rhoA = 1e-300"),
    ("EI", "1e-30", "below 1e-06 Hz"),
]
_DOORS = ["knowledge file", "--set", "plant file", "identified-model file", "scenario file", "TUI field"]


def _through(door, slot, value, folder):
    """Bring ``slot = value`` in by ``door``; (exit code, stderr, the file it came in, if any)."""
    listed = value.startswith("[")
    if listed and door in ("--set", "identified-model file", "TUI field", "plant file"):
        return None  # these doors take numbers only; a list there is refused as not a number
    if door == "knowledge file":
        path = folder / "kb.toml"
        path.write_text(_set_key(BEAMS.read_text(), "[frames.ClMass]", slot, value))
        return (*run("--kb", path, "modes", "ClMass")[::2], path)
    if door == "--set":
        return (*run("simulate", "ClMass", "--set", f"{slot}={value}", "-o", folder / "x.npz")[::2], None)
    if door == "plant file":
        path = folder / "plant.toml"
        path.write_text(_set_key((ROOT / "examples" / "plant_clmass.toml").read_text(), "[overrides]", slot, value))
        return (*run("simulate", path, "-o", folder / "x.npz")[::2], path)
    if door == "identified-model file":
        path = folder / "ident.json"
        path.write_text(json.dumps({"model": "ClMass", "parameters": {slot: float(value)}}))
        return (*run("design", path, "--r", "1")[::2], path)
    if door == "scenario file":
        path = folder / "scenario.toml"
        text = (ROOT / "tests" / "loop" / "short.toml").read_text()
        text = text.replace('knowledge = "beams.toml"', f'knowledge = "{BEAMS.as_posix()}"')
        entry = f"{{ {slot} = {value} }}" if slot == "EI" else f"{{ EI = 8.505, {slot} = {value} }}"
        path.write_text(text.replace("overrides = { EI = 8.505 }", f"overrides = {entry}"))
        return (*run("run", path, "--method", "fixed")[::2], path)
    # The Measure tab's overrides field: its text goes to parse_overrides, then simulate_test
    # in a worker, which shows a CmrKbError's text (tui/measure_view.py).
    from cmr_kb.errors import CmrKbError
    from cmr_kb.kb import load_knowledge
    from cmr_kb.measure import simulate_test
    from cmr_kb.measure.plant import parse_overrides

    try:
        overrides = parse_overrides(f"{slot}={value}".split())
        simulate_test(load_knowledge(BEAMS), "ClMass", overrides, duration=0.5)
    except CmrKbError as exc:
        return 2, f"overrides: {exc}", None
    return 0, "", None


@pytest.mark.parametrize("door", _DOORS)
@pytest.mark.parametrize("slot,value,says", _IMPOSSIBLE, ids=[f"{s}={v}" for s, v, _ in _IMPOSSIBLE])
def test_physically_impossible_input_is_refused_by_every_door(tmp_path, door, slot, value, says):
    outcome = _through(door, slot, value, tmp_path)
    if outcome is None:
        return  # not a door for a list slot (the row of a number slot covers the door)
    code, err, path = outcome
    lines = err.strip().splitlines()
    assert code == 2 and lines, err
    assert "Traceback" not in err and "Warning" not in err
    assert says in lines[0] or says in err, err
    if path is not None and says == slot:  # a slot's bound: the message names the file it came in
        assert str(path) in lines[0] or "cmr-kb:" in lines[0], err
    assert not list(tmp_path.glob("x.npz")) and not list(tmp_path.glob(".x.npz*"))


def test_the_third_fuzz_run_s_internal_errors(tmp_path):
    """benchmarks/fuzz.py --cases 5000 --seed 0 after the CLI's last guard found these two."""
    # A UFF packet (dataset 55) whose node number is -inf: int() of it overflowed.
    code, _, _ = run("simulate", "ClMass", "--duration", "10", "-o", tmp_path / "sim.npz")
    assert code == 0
    assert run("frf", tmp_path / "sim.npz", "-o", tmp_path / "frf.npz")[0] == 0
    assert run("modal", tmp_path / "frf.npz", "-o", tmp_path / "packet.uff")[0] == 0
    text = (tmp_path / "packet.uff").read_text()
    lines = text.splitlines(keepends=True)
    node = next(i for i, line in enumerate(lines) if line.strip() == "4" and i > 20)  # a node number of dataset 55
    bad = tmp_path / "bad.uff"
    bad.write_text("".join(lines[:node] + ["  -1e309\n"] + lines[node + 1 :]))
    code, _, err = run("identify", bad)
    assert code == 2 and "internal error" not in err and str(bad) in err, err
    # An event log whose time is an integer of 400 digits: formatting it as a float overflowed.
    log = tmp_path / "events.jsonl"
    log.write_text('{"type": "packet", "seq": 0, "t": ' + "9" * 400 + ', "h": 0.5, "status": "ok"}\n')
    code, out, err = run("log", "show", log)
    assert code == 0 and err == "" and "packet #0: ok h=0.5" in out


def test_a_packet_frequency_below_the_elastic_floor_is_refused_not_overflowed(tmp_path):
    # Fuzz (5,000 cases, seed 3): a frequency of 1e-320 Hz reached J and leaked an overflow warning.
    import warnings

    packet = tmp_path / "p.json"
    packet.write_text('{"frequencies_hz": [1e-320, 9.8, 27.4, 53.7]}')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        code, out, err = run("monitor", packet, "--model", "ClFree")
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and "below 1e-06 Hz" in err and "p.json" in err


# -- sizes and numbers bounded before anything is allocated or computed --------------------------
def _npz_with_member(path, arrays, name, shape):
    """``arrays`` saved to ``path`` plus a member ``name`` whose header claims ``shape``, with
    only a few bytes of data behind it."""
    import zipfile

    np.savez(path, **arrays)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": shape})
    with zipfile.ZipFile(path, "a") as z:
        z.writestr(name + ".npy", header.getvalue() + b"\0" * 64)  # the header writes the magic too


def test_an_npz_member_claiming_a_huge_shape_is_refused_by_its_header(tmp_path, measurement):
    arrays = dict(measurement["sim.npz"])
    del arrays["responses"]
    path = tmp_path / "huge.npz"
    _npz_with_member(path, arrays, "responses", (10**12,))
    code, _, err = run("frf", path, "-o", tmp_path / "frf.npz")
    assert code == 2
    line = one_located_line(err, path)
    assert "'responses' has shape (1000000000000,)" in line and "(50,000,000)" in line


def test_an_unused_member_of_an_npz_is_not_read(tmp_path, measurement):
    # A member no measurement has, claiming 2 GB: read whole, it failed; it is left in the file.
    path = tmp_path / "extra.npz"
    _npz_with_member(path, dict(measurement["sim.npz"]), "holiday_photos", (250_000_000,))
    code, out, err = run("frf", path, "-o", tmp_path / "frf.npz")
    assert code == 0, err


def test_a_json_packet_with_a_5000_digit_integer_is_one_located_line(tmp_path):
    packet = tmp_path / "p.json"
    packet.write_text('{"frequencies_hz": [' + "9" * 5000 + ", 9.8, 27.4, 53.7]}")
    for argv in (["monitor", packet, "--model", "ClFree"], ["identify", packet]):
        code, _, err = run(*argv)
        assert code == 2 and "more than 4300 digits" in one_located_line(err, packet)


def test_design_on_an_identified_model_of_length_1e_300_is_refused(tmp_path):
    path = tmp_path / "ident.json"
    path.write_text(json.dumps({"model": "ClMass", "parameters": {"length": 1e-300}}))
    code, _, err = run("design", path, "--r", "1")
    assert code == 2 and "internal error" not in err
    assert "slot 'length'" in err and "beyond double precision" in err


@pytest.mark.parametrize(
    "slot,value,says",
    [
        ("EI", "1e308", "slot 'EI': EI = 1e+308"),
        ("rhoA", "1e-308", "slot 'rhoA'"),
        ("EI_zones", "[" + ", ".join(["1.0"] * 3000) + "]", "3000 zones, more than the beam's"),
    ],
)
def test_kb_check_refuses_what_every_command_refuses(tmp_path, slot, value, says):
    path = tmp_path / "kb.toml"
    path.write_text(_set_key(BEAMS.read_text(), "[frames.ClMass]", slot, value))
    code, _, err = run("kb", "check", "--kb", path)
    assert code == 2 and says in one_located_line(err, path)
    code, _, err = run("--kb", path, "modes", "ClFree")
    assert code == 2 and says in err


@pytest.mark.parametrize(
    "value", ["{" + "a = {" * 60 + "b = 1" + "}" * 61, "[" + "{a = [" * 40 + "1" + "]}" * 40 + "]"]
)
def test_a_nested_value_in_a_named_slot_is_a_short_line(tmp_path, value):
    path = tmp_path / "kb.toml"
    path.write_text(_set_key(BEAMS.read_text(), "[frames.ClMass]", "left", value))
    code, _, err = run("kb", "check", path)
    line = one_located_line(err, path)
    assert code == 2 and len(line) < 200 and ("not a table" in line or "not a list" in line)


@pytest.mark.parametrize(
    "argv,says",
    [
        (["simulate", "ClMass", "--elements", "20000", "-o", "{out}"], "--elements: must be between 1 and 2000"),
        (["simulate", "ClMass", "--duration", "1e308", "--fs", "1e308", "-o", "{out}"], "above the 4 GiB"),
    ],
)
def test_simulation_sizes_are_bounded_with_the_bound_named(tmp_path, argv, says):
    code, _, err = run(*[a.replace("{out}", str(tmp_path / "x.npz")) for a in argv])
    assert code == 2 and says in err and len(err.strip().splitlines()) == 1, err
    assert list(tmp_path.iterdir()) == []
