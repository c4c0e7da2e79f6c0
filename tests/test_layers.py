"""The import graph points downward (issue 14, item 1): no module imports one above it.

Layers, bottom up: toolkit, models, backends and code generation, simulation
and analysis, faces (see the package docstring). Every ``from .x import`` and
``from scooter.x import`` in the package, at any depth (function-level imports
too), is checked.
"""
import ast
from pathlib import Path

import scooter

ROOT = Path(scooter.__file__).parent


def _imports(path):
    rel = path.relative_to(ROOT).with_suffix("").parts
    package = list(rel[:-1]) if path.name != "__init__.py" else list(rel[:-1])
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)]
                if node.module:
                    out.add(".".join(base + node.module.split(".")))
                else:
                    out.update(".".join(base + [a.name]) for a in node.names)
            elif node.module and node.module.startswith("scooter."):
                out.add(node.module[len("scooter."):])
    return out


def _layer(module):
    top = module.split(".")[0]
    return scooter.LAYERS.get(top)


def test_every_module_has_a_layer():
    missing = [p.stem for p in ROOT.glob("*.py") if _layer(p.stem) is None]
    assert not missing


def test_no_module_imports_one_above_it():
    upward = []
    for path in sorted(ROOT.rglob("*.py")):
        module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
        mine = _layer(module)
        for target in _imports(path):
            theirs = _layer(target)
            if theirs is not None and mine is not None and theirs > mine:
                upward.append(f"{module} (layer {mine}) imports {target} (layer {theirs})")
    assert upward == []


def test_the_generic_layers_name_no_vehicle():
    """Code generation, backends and the stepping loop know a DerivedModel only."""
    for name in ("codegen.py", "integration.py", "backends/base.py",
                 "backends/numba_backend.py", "backends/lambdify_backend.py"):
        targets = _imports(ROOT / name)
        assert not targets & {"model", "initial", "bicycle", "disc", "scenarios",
                              "parameters", "simulate"}, name
