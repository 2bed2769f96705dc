"""Each package's __all__ names exist, and every public name is documented."""

import importlib
import inspect

import pytest

PACKAGES = ["cmr_kb", "cmr_kb.kb", "cmr_kb.structures", "cmr_kb.measure", "cmr_kb.identify", "cmr_kb.rules"]


@pytest.mark.parametrize("name", PACKAGES)
def test_all_is_true(name):
    module = importlib.import_module(name)
    assert len(module.__all__) == len(set(module.__all__))
    for item in module.__all__:
        assert hasattr(module, item), f"{name}.{item}"


@pytest.mark.parametrize("name", PACKAGES)
def test_public_functions_and_classes_have_docstrings(name):
    module = importlib.import_module(name)
    for item in module.__all__:
        obj = getattr(module, item)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            assert inspect.getdoc(obj), f"{name}.{item} has no docstring"


def test_errors_derive_from_the_project_root_and_builtins():
    from cmr_kb import errors

    assert issubclass(errors.KnowledgeFileError, errors.CmrKbError) and issubclass(errors.KnowledgeFileError, ValueError)
    assert issubclass(errors.PacketError, ValueError)
    assert issubclass(errors.InputFileNotFoundError, FileNotFoundError)
    assert issubclass(errors.UnknownFrameError, LookupError)
    assert issubclass(errors.ModelError, ValueError)


def test_lower_layers_do_not_import_higher_ones():
    import ast
    from pathlib import Path

    order = ["kb", "structures", "measure", "identify", "control", "rules", "loop"]
    root = Path(__file__).resolve().parents[1] / "cmr_kb"
    for i, layer in enumerate(order):
        folder = root / layer
        if not folder.is_dir():
            continue
        higher = {f"cmr_kb.{h}" for h in order[i + 1:]} | {"cmr_kb.cli", "tui"}
        for path in folder.rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                    [node.module or ""] if isinstance(node, ast.ImportFrom) else []
                for n in names:
                    assert not any(n == h or n.startswith(h + ".") for h in higher), f"{path} imports {n}"
