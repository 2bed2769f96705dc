"""Packaging: one version, read by the build and printed by ``cmr-kb --version``."""

import importlib.metadata
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import cmr_kb

ROOT = Path(__file__).resolve().parents[1]


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_version_is_defined_once_in_the_package():
    project = _pyproject()
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    source = (ROOT / project["tool"]["hatch"]["version"]["path"]).read_text()
    # hatch's regex source: one `__version__ = "..."` line, a PEP 440 release.
    (found,) = re.findall(r'^__version__ = "([^"]+)"$', source, flags=re.M)
    assert re.fullmatch(r"\d+\.\d+\.\d+", found) and found == cmr_kb.__version__


def test_cmr_kb_version_prints_the_version():
    done = subprocess.run(
        [sys.executable, "-m", "cmr_kb", "--version"], cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0 and done.stdout == f"cmr-kb {cmr_kb.__version__}\n" and done.stderr == ""


def test_an_installed_distribution_carries_the_same_version():
    # In CI the project is installed (`pip install '.[test]'`): the wheel's metadata,
    # written by hatch from __init__.py, must agree with the package imported here.
    try:
        installed = importlib.metadata.version("cmr-kb")
    except importlib.metadata.PackageNotFoundError:
        installed = cmr_kb.__version__  # a bare checkout: nothing installed to disagree
    assert installed == cmr_kb.__version__


def test_license_is_an_spdx_expression_with_its_file():
    project = _pyproject()["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text
