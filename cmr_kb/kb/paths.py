"""Where the shipped knowledge files are, from any working directory."""

from __future__ import annotations

from pathlib import Path

__all__ = ["default_knowledge_path", "shipped_knowledge_dir"]


def shipped_knowledge_dir() -> Path:
    """The folder of shipped knowledge files.

    In an installed wheel it is ``cmr_kb/knowledge`` (the build copies the
    top-level ``knowledge/`` there); in a source checkout or an editable
    install it is ``knowledge/`` beside the package.
    """
    package = Path(__file__).resolve().parents[1]
    for candidate in (package / "knowledge", package.parent / "knowledge"):
        if (candidate / "beams.toml").is_file():
            return candidate
    return package.parent / "knowledge"


def default_knowledge_path() -> Path:
    """The shipped ``beams.toml``, the default for ``--kb``."""
    return shipped_knowledge_dir() / "beams.toml"
