"""`cmr-kb identify PACKET` loads no signal processing, optimisation, rules engine, TUI or plotting (issue 12).

The identify path needs numpy, scipy.linalg, networkx and pydantic; the modules below
cost 0.5 s of start-up between them (scipy.signal pulls scipy.stats) and belong to
other commands.  The check runs in a fresh interpreter, since this test process has
long imported them all.
"""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Modules the identify path must not import (each with its top-level package's submodules).
FORBIDDEN = ("scipy.optimize", "scipy.signal", "scipy.stats", "experta", "textual", "matplotlib", "dask", "tomlkit")

_PROBE = """
import contextlib, io, json, sys
from cmr_kb.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    code = main(["identify", sys.argv[1]])
print(json.dumps({"code": code, "out": out.getvalue(), "modules": sorted(sys.modules)}))
"""


def _identify_in_fresh_interpreter(packet: Path) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, str(packet)], cwd=ROOT, capture_output=True, text=True, check=True, timeout=120
    )
    return json.loads(done.stdout)


def test_identify_of_a_packet_imports_none_of_the_heavy_modules():
    probe = _identify_in_fresh_interpreter(ROOT / "examples" / "clmass_packet.toml")
    # It did identify: the example packet is ClMass with 10 % noise (its `source`), found by best-first.
    assert probe["code"] == 0 and "model: ClMass" in probe["out"]
    loaded = [name for name in probe["modules"] if any(name == bad or name.startswith(bad + ".") for bad in FORBIDDEN)]
    assert loaded == []


def test_the_lazy_identify_names_still_load_on_first_use():
    # The parameter identification stays reachable from the package, and is the module's own object.
    import cmr_kb.identify as identify
    from cmr_kb.identify.cycle import identify_cycle
    from cmr_kb.identify.parameters import identify_parameters

    assert identify.identify_cycle is identify_cycle and identify.identify_parameters is identify_parameters
    assert set(identify.__all__) <= set(dir(identify))
