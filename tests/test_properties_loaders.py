"""Property-based tests (hypothesis) for every loader: a mutated valid file gives a valid
result or a located error, never another exception and never a leaked warning.

The mutations are those of issue 10, section 5: byte flips, truncation, deleted and
duplicated lines, type swaps, huge and non-finite numbers, deep nesting, non-UTF-8
bytes; for NPZ files, fields dropped or replaced by arrays of any dtype and shape.
Example counts are bounded (the whole module runs in well under a minute);
``benchmarks/fuzz.py`` runs thousands of whole commands.
"""

from __future__ import annotations

import io
import re
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings  # the `test` extra
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from cmr_kb.errors import CmrKbError, InputFileNotFoundError, LocatedError
from tests.conftest import BEAMS, ROOT
from tests.fuzzing import make_seeds

#: Bounded: about 1,100 loads in all, each a few milliseconds (a UFF read some tens).
EXAMPLES = 100
_SETTINGS = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.function_scoped_fixture],
)

_HOSTILE_VALUES = [
    "0",
    "-1",
    "-0.0",
    "1e309",
    "-1e309",
    "nan",
    "inf",
    "-inf",
    "1e-320",
    "1e300",
    "9" * 400,
    "1e9",
    "0.5",
    "[]",
    '"x"',
    "[1, [2]]",
    "{}",
    "true",
    '"' + "Q" * 5000 + '"',
]


@st.composite
def mutated(draw, data: bytes) -> bytes:
    """``data`` with one hostile mutation."""
    text = data.decode("utf-8")
    lines = text.splitlines(keepends=True)
    kind = draw(
        st.sampled_from(
            ["number", "delete", "duplicate", "truncate", "nesting", "type", "flip", "non-utf8", "empty", "float"]
        )
    )
    if kind == "number":
        numbers = list(re.finditer(r"(?<![\w.])-?\d+(\.\d+)?(e-?\d+)?(?![\w.])", text))
        if numbers:
            m = numbers[draw(st.integers(0, len(numbers) - 1))]
            new = draw(st.sampled_from(_HOSTILE_VALUES))
            return (text[: m.start()] + new + text[m.end() :]).encode()
    if kind == "float":  # any float hypothesis can think of, written as TOML and JSON read it
        numbers = list(re.finditer(r"(?<![\w.])-?\d+\.\d+(e-?\d+)?(?![\w.])", text))
        if numbers:
            m = numbers[draw(st.integers(0, len(numbers) - 1))]
            value = draw(st.floats(allow_nan=False, allow_infinity=False))
            return (text[: m.start()] + repr(value) + text[m.end() :]).encode()
    if kind in ("delete", "duplicate", "type", "nesting") and lines:
        i = draw(st.integers(0, len(lines) - 1))
        if kind == "delete":
            return "".join(lines[:i] + lines[i + 1 :]).encode()
        if kind == "duplicate":
            return "".join(lines[: i + 1] + lines[i:]).encode()
        if kind == "nesting":
            depth = draw(st.sampled_from([30, 1000, 5000]))
            return "".join(lines[:i] + ["deep = " + "[" * depth + "1" + "]" * depth + "\n"] + lines[i:]).encode()
        if "=" in lines[i] or ":" in lines[i]:
            sep = "=" if "=" in lines[i] else ":"
            key = lines[i].split(sep, 1)[0]
            new = draw(st.sampled_from(['"text"', "[1, 2]", "{a = 1}", "[]", "true", "[[1], [2, 3]]", "{}"]))
            return "".join(lines[:i] + [f"{key}{sep} {new}\n"] + lines[i + 1 :]).encode()
    if kind == "truncate":
        return data[: draw(st.integers(0, len(data)))]
    if kind == "non-utf8" and data:
        i = draw(st.integers(0, len(data)))
        return data[:i] + draw(st.sampled_from([b"\xff", b"\xfe\xfe", b"\xc3", b"\xed\xa0\x80"])) + data[i:]
    if kind == "empty":
        return b""
    raw = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        if raw:
            raw[draw(st.integers(0, len(raw) - 1))] = draw(st.integers(0, 255))
    return bytes(raw)


@st.composite
def mutated_npz(draw, data: bytes) -> bytes:
    """An NPZ file with one field dropped or replaced by an array of any dtype and shape."""
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    key = draw(st.sampled_from(sorted(arrays)))
    if draw(st.booleans()) and len(arrays) > 1:
        del arrays[key]
    else:
        dtype = draw(st.sampled_from([np.float64, np.int64, np.complex128, np.bool_, np.float32]))
        shape = draw(hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=6))
        arrays[key] = draw(hnp.arrays(dtype, shape))
    out = io.BytesIO()
    np.savez(out, **arrays)
    return out.getvalue()


class _Quiet:
    """Seed files, shown short in hypothesis's report of a failing example."""

    def __init__(self, files):
        self.files = files

    def add(self, name, data):
        self.files[name] = data

    def __repr__(self):
        return f"<{len(self.files)} seed files>"


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    folder = tmp_path_factory.mktemp("seeds")
    made = _Quiet(make_seeds(folder).files)
    scenario = (ROOT / "tests" / "loop" / "short.toml").read_text()
    made.add(
        "scenario.toml", scenario.replace('knowledge = "beams.toml"', f'knowledge = "{BEAMS.as_posix()}"').encode()
    )
    return made


@pytest.fixture(scope="module")
def workdir():
    with tempfile.TemporaryDirectory() as folder:
        yield Path(folder)


@pytest.fixture(scope="module")
def kb():
    from cmr_kb.kb import load_knowledge

    return load_knowledge(BEAMS)


def _load_or_locate(load, path: Path, data: bytes, allowed: tuple[type[Warning], ...] = ()):
    """Write ``data`` to ``path`` and load it: a result, or a CmrKbError that names the file.
    No warning may escape but the ``allowed`` ones, each naming the file."""
    path.write_bytes(data)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = load(path)
        except LocatedError as exc:
            assert exc.problems and all(
                p.file == str(path) or (p.file or "").endswith(".toml") for p in exc.problems
            ), str(exc)
            assert all(len(p.message) <= 1000 for p in exc.problems)
            result = None
        except InputFileNotFoundError as exc:  # a referenced file (a plant's or a scenario's knowledge)
            result = None
            assert str(exc).endswith("not found")
        except CmrKbError as exc:  # UnknownFrameError, ModelError: one line, no file of their own
            assert "\n" not in str(exc)
            result = None
    stray = [w for w in caught if not (issubclass(w.category, allowed) and str(path) in str(w.message))]
    assert not stray, [f"{w.category.__name__}: {w.message}" for w in stray]
    return result


# -- one property per loader ------------------------------------------------------------------
@_SETTINGS
@given(data=st.data())
def test_knowledge_files(seeds, workdir, data):
    from cmr_kb.kb import load_knowledge

    text = data.draw(mutated(seeds.files["beams.toml"]))
    kb = _load_or_locate(load_knowledge, workdir / "kb.toml", text)
    if kb is not None:
        assert kb.candidates()  # a valid result is a usable model space


@_SETTINGS
@given(
    name=st.sampled_from(["clmass_packet.toml", "supported_packet.json", "lab_freefree_packet.toml"]), data=st.data()
)
def test_packets(seeds, workdir, name, data):
    from cmr_kb.measure import load_packet

    packet = _load_or_locate(load_packet, workdir / f"packet{Path(name).suffix}", data.draw(mutated(seeds.files[name])))
    if packet is not None:
        assert np.all(np.isfinite(packet.omega)) and np.all(packet.omega > 0)


@_SETTINGS
@given(name=st.sampled_from(["sim.npz", "frf.npz"]), data=st.data())
def test_npz_measurements(seeds, workdir, name, data):
    from cmr_kb.measure import read_measurement

    measurement = _load_or_locate(read_measurement, workdir / name, data.draw(mutated_npz(seeds.files[name])))
    if measurement is not None:
        assert len(measurement.sensors_x) >= 1


@_SETTINGS
@given(data=st.data())
def test_csv_measurements(seeds, workdir, data):
    from cmr_kb.measure import read_measurement

    measurement = _load_or_locate(read_measurement, workdir / "sim.csv", data.draw(mutated(seeds.files["sim.csv"])))
    if measurement is not None:
        assert np.all(np.isfinite(measurement.responses))


@settings(_SETTINGS, max_examples=EXAMPLES // 2)  # a UFF read is the slowest of the loaders
@given(name=st.sampled_from(["sim.uff", "packet.uff"]), data=st.data())
def test_uff_58_55_15(seeds, workdir, name, data):
    from cmr_kb.measure.uff import read_uff

    _load_or_locate(read_uff, workdir / name, data.draw(mutated(seeds.files[name])))


@_SETTINGS
@given(name=st.sampled_from(["plant_clmass.toml", "plant_moment_rate.toml"]), data=st.data())
def test_plant_files(seeds, workdir, kb, name, data):
    from cmr_kb.measure import load_plant

    plant = _load_or_locate(lambda p: load_plant(p, kb), workdir / "plant.toml", data.draw(mutated(seeds.files[name])))
    if plant is not None:
        assert plant.sensors and 0 <= plant.spec.damping_ratio < 1


@_SETTINGS
@given(data=st.data())
def test_scenario_files(seeds, workdir, data):
    from cmr_kb.loop import load_scenario

    _load_or_locate(load_scenario, workdir / "scenario.toml", data.draw(mutated(seeds.files["scenario.toml"])))


@_SETTINGS
@given(name=st.sampled_from(["rule_healthy.toml", "rule_persistence.toml", "rule_identification.toml"]), data=st.data())
def test_rule_tests(seeds, workdir, name, data):
    from cmr_kb.rules.scripted import load_rule_test

    test = _load_or_locate(load_rule_test, workdir / "rule.toml", data.draw(mutated(seeds.files[name])))
    if test is not None:
        assert test.name is not None


@_SETTINGS
@given(data=st.data())
def test_event_logs(seeds, workdir, data):
    from cmr_kb.rules import format_event, read_events
    from cmr_kb.rules.eventlog import TornLogWarning

    # A torn last line (a truncated write) is left out with a warning naming the file and line.
    events = _load_or_locate(
        lambda p: list(read_events(p)),
        workdir / "events.jsonl",
        data.draw(mutated(seeds.files["events.jsonl"])),
        allowed=(TornLogWarning,),
    )
    for event in events or []:
        assert isinstance(format_event(event), str)  # `log show` prints any valid event


@_SETTINGS
@given(data=st.data())
def test_identified_model_files(seeds, workdir, kb, data):
    from cmr_kb.identify import load_identified

    _load_or_locate(
        lambda p: load_identified(p, kb), workdir / "ident.json", data.draw(mutated(seeds.files["ident.json"]))
    )


# -- argument validation: --set / --prior / the TUI's overrides field ---------------------------
@_SETTINGS
@given(
    slot=st.sampled_from(
        ["EI", "rhoA", "length", "tip_mass", "elements", "damping_ratio", "left_k", "EI@zone2", "sensors_x", "E1", ""]
    ),
    value=st.one_of(st.floats(), st.integers(-(10**400), 10**400).map(str), st.text(max_size=30)),
)
def test_slot_overrides(slot, value):
    from cmr_kb.measure.plant import parse_overrides

    try:
        parsed = parse_overrides([f"{slot}={value}"])
    except CmrKbError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 400
        return
    assert set(parsed) == {slot} and np.isfinite(parsed[slot])
