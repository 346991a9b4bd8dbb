"""The package's layers (docs/ARCHITECTURE.md): a module imports only from its own layer of
its own package or from lower layers, never from a higher one or from another package of its
own layer (the engine and the analysis know nothing of each other)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "taichi_pile"

# lowest first; a module path is matched by its longest prefix here
LAYERS = {
    "laws": 0, "geometry": 0, "io.atomic": 0, "io.errors": 0, "io.toml": 0, "processes": 0,
    "config": 1, "progress": 1,
    "io": 2,
    "engine": 3, "analysis": 3,
    "viz": 4,
    "experiments": 5,
    "cli": 6, "__init__": 6,
}


def _unit(module: str) -> str:
    """The entry of LAYERS that a dotted module path (without 'taichi_pile.') belongs to."""
    parts = module.split(".")
    for k in range(len(parts), 0, -1):
        if ".".join(parts[:k]) in LAYERS:
            return ".".join(parts[:k])
    raise KeyError(f"taichi_pile.{module} has no layer in tests/test_layers.py")


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        parts = list(rel.parts)
        is_package = parts[-1] == "__init__"
        if is_package and len(parts) > 1:
            parts = parts[:-1]
        yield ".".join(parts), path, is_package


def _imports(module: str, path: Path, is_package: bool):
    """Every taichi_pile module that `module` imports, lazily or not, as dotted paths."""
    package = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("taichi_pile."):
                    yield alias.name.removeprefix("taichi_pile."), node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
            elif node.module and node.module.startswith("taichi_pile"):
                base = []
            else:
                continue
            target = node.module.removeprefix("taichi_pile").lstrip(".") if node.level == 0 else node.module
            target_parts = base + (target.split(".") if target else [])
            if target_parts:
                yield ".".join(target_parts), node.lineno
            else:  # "from . import x" at the top of the package
                for alias in node.names:
                    yield alias.name, node.lineno


def test_every_module_has_a_layer():
    for module, _path, _pkg in _modules():
        _unit(module)


@pytest.mark.parametrize("module, path, is_package", list(_modules()), ids=lambda v: str(v))
def test_imports_run_downwards(module, path, is_package):
    own = _unit(module)
    for target, line in _imports(module, path, is_package):
        try:
            other = _unit(target)
        except KeyError:
            continue  # a name imported from a package's __init__, e.g. "from . import __version__"
        same_package = other.split(".")[0] == own.split(".")[0]
        if other == own or own == "__init__" or (same_package and LAYERS[other] == LAYERS[own]):
            continue
        assert LAYERS[other] < LAYERS[own], (
            f"taichi_pile/{path.relative_to(PACKAGE)}:{line} imports taichi_pile.{target} "
            f"(layer {LAYERS[other]}, {other}) from layer {LAYERS[own]} ({own})")


def test_the_checker_sees_a_violation(tmp_path):
    """The check itself can fail: an engine module importing the CLI is caught."""
    fake = tmp_path / "simulation.py"
    fake.write_text("from ..cli import main\nfrom ..config import Config\n")
    found = [(t, _unit(t)) for t, _ in _imports("engine.simulation", fake, False)]
    assert found == [("cli", "cli"), ("config", "config")]
    assert LAYERS["cli"] > LAYERS["engine"]
