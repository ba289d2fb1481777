"""The import graph of scpm: dependencies point one way, from geometry up to the CLI,
and no module imports another package's private names."""

from __future__ import annotations

import ast
from pathlib import Path

import scpm

ROOT = Path(scpm.__file__).parent

LAYERS = [
    {"_arrays", "_batching", "_cache", "_files", "_linalg", "_pytree", "errors"},  # shared helpers, no science
    {"se3", "paths", "mechanisms"},  # geometry
    {"sc"},
    {"dynamics"},
    {"planner", "studies"},
    {"pipeline"},
    {"io"},
    {"reproduce"},  # the paper's examples, run from the bundled scenario files
    {"plotting"},
    {"commands", "cli", "__main__"},
]
"""Bottom to top: a module may import its own layer and the ones below it."""


def _layer(module: str) -> int:
    top = module.split(".")[1]
    return next(i for i, members in enumerate(LAYERS) if top in members)


def _imports(folder: Path = ROOT):
    """(importing module, imported module, imported names) for every run-time scpm import
    in the Python files under ``folder`` (scpm itself by default)."""
    for file in sorted(folder.rglob("*.py")):
        parts = file.relative_to(folder.parent).with_suffix("").parts
        module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        if module == "scpm":
            continue
        tree = ast.parse(file.read_text(encoding="utf-8"))
        type_only = {
            id(inner)
            for node in ast.walk(tree)
            if isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")
            for inner in ast.walk(node)
        }
        for node in ast.walk(tree):
            if id(node) in type_only:
                continue  # annotations only: no import at run time
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("scpm."):
                yield module, node.module, [alias.name for alias in node.names]
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("scpm."):
                        yield module, alias.name, []


def test_every_package_has_a_layer():
    for module, target, _ in _imports():
        _layer(module), _layer(target)  # raises StopIteration for a package without one


def test_imports_point_from_geometry_up_to_the_cli():
    upward = sorted({(m, t) for m, t, _ in _imports() if _layer(t) > _layer(m)})
    assert not upward, f"imports against the layers: {upward}"


def test_no_module_imports_another_packages_private_names():
    found = []
    for module, target, names in _imports():
        if module.split(".")[1] == target.split(".")[1] or _layer(target) == 0:
            continue  # within a package, or the shared helpers at the bottom
        found += [f"{module}: {target}.{n}" for n in names if n.startswith("_")]
        if any(part.startswith("_") for part in target.split(".")[2:]):
            found.append(f"{module}: {target}")
    assert not found, found


def test_tests_benchmarks_and_tools_use_no_private_names_of_scpm():
    # They use scpm as a user would; only the shared helpers (the program cache, which
    # tests/conftest.py points at a folder of the test run's own) are theirs to reach.
    repository = ROOT.parents[1]
    found = []
    for folder in ("tests", "benchmarks", "tools"):
        for module, target, names in _imports(repository / folder):
            if _layer(target) == 0:
                continue
            found += [f"{module}: {target}.{n}" for n in names if n.startswith("_")]
            if any(part.startswith("_") for part in target.split(".")[1:]):
                found.append(f"{module}: {target}")
    assert not found, found
