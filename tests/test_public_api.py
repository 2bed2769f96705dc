"""Each package's __all__ names exist, and every public name is documented."""

import ast
import importlib
import inspect

import pytest

PACKAGES = [
    "cmr_kb",
    "cmr_kb.kb",
    "cmr_kb.structures",
    "cmr_kb.modal",
    "cmr_kb.measure",
    "cmr_kb.identify",
    "cmr_kb.rules",
]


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

    assert issubclass(errors.KnowledgeFileError, errors.CmrKbError) and issubclass(
        errors.KnowledgeFileError, ValueError
    )
    assert issubclass(errors.PacketError, ValueError)
    assert issubclass(errors.InputFileNotFoundError, FileNotFoundError)
    assert issubclass(errors.UnknownFrameError, LookupError)
    assert issubclass(errors.ModelError, ValueError)


# The layering test is tests/test_layers.py (every module of cmr_kb and tui, cycles included).


def test_the_modal_data_types_are_exported_from_the_modal_layer_only():
    # One home per name: measurement produces packets but does not re-export their type.
    import cmr_kb.measure
    import cmr_kb.modal

    assert {"ModalPacket", "PlantRecord", "packet_from_mapping"} <= set(cmr_kb.modal.__all__)
    for name in cmr_kb.modal.__all__:
        assert name not in cmr_kb.measure.__all__ and not hasattr(cmr_kb.measure, name), name


LAYER_PACKAGES = [
    "cmr_kb.kb",
    "cmr_kb.structures",
    "cmr_kb.modal",
    "cmr_kb.measure",
    "cmr_kb.identify",
    "cmr_kb.control",
    "cmr_kb.rules",
    "cmr_kb.loop",
    "cmr_kb.campaign",
]


def test_a_name_exported_by_two_packages_is_one_thing():
    # Distinct concepts get distinct names (measure's EXTRACTION_METHODS, the loop's METHODS).
    seen: dict[str, tuple[str, object]] = {}
    clashes = []
    for package in LAYER_PACKAGES:
        module = importlib.import_module(package)
        for name in module.__all__:
            value = getattr(module, name)
            if name in seen and seen[name][1] is not value:
                clashes.append(f"{name}: {seen[name][0]} and {package}")
            seen.setdefault(name, (package, value))
    assert clashes == []


LAZY_PACKAGES = ["cmr_kb", "cmr_kb.identify", "cmr_kb.measure"]


def _lazy_tables(package: str) -> tuple[dict[str, str], dict[str, str]]:
    """The package's ``_EXPORTS`` (name -> module) and its ``if TYPE_CHECKING:`` imports (name -> module)."""
    module = importlib.import_module(package)
    tree = ast.parse(inspect.getsource(module))
    exports: dict[str, str] = {}
    typed: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", None) == "_EXPORTS":
            exports = ast.literal_eval(node.value)
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom), ast.dump(imp)
                for alias in imp.names:
                    typed[alias.asname or alias.name] = imp.module or ""
    return exports, typed


@pytest.mark.parametrize("package", LAZY_PACKAGES)
def test_a_lazy_package_lists_each_name_once_and_types_it_from_the_same_module(package):
    # __all__ is derived from _EXPORTS; the TYPE_CHECKING block must name the same modules.
    exports, typed = _lazy_tables(package)
    assert exports and typed == exports
    assert set(exports) <= set(importlib.import_module(package).__all__)
