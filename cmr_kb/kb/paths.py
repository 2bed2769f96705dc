"""Where the shipped knowledge files are, from any working directory."""

from __future__ import annotations

from pathlib import Path

__all__ = ["default_knowledge_path", "shipped_knowledge_dir", "shipped_data_dir"]


def shipped_data_dir(folder: str, marker: str) -> Path:
    """A folder of shipped data files (``knowledge``, ``scenarios``), found by its ``marker`` file.

    In an installed wheel it is ``cmr_kb/<folder>`` (the build copies the top-level
    folder there); in a source checkout or an editable install it is ``<folder>/``
    beside the package.
    """
    package = Path(__file__).resolve().parents[1]
    for candidate in (package / folder, package.parent / folder):
        if (candidate / marker).is_file():
            return candidate
    return package.parent / folder


def shipped_names(directory: Path) -> list[str]:
    """The names of the input files (``*.toml``) in a shipped folder, sorted: what a user may
    give by name (``siso_sequence``, ``lab_beams``)."""
    return sorted(p.stem for p in directory.glob("*.toml"))


def shipped_knowledge_dir() -> Path:
    """The folder of shipped knowledge files.

    In an installed wheel it is ``cmr_kb/knowledge`` (the build copies the
    top-level ``knowledge/`` there); in a source checkout or an editable
    install it is ``knowledge/`` beside the package.
    """
    return shipped_data_dir("knowledge", "beams.toml")


def default_knowledge_path() -> Path:
    """The shipped ``beams.toml``, the default for ``--kb``."""
    return shipped_knowledge_dir() / "beams.toml"
