"""The import graph points downward (issue 14, item 1): no module imports one above it.

Layers, bottom up, one sub-package each: toolkit, models, backends (and code
generation), analysis (simulation and analysis), faces (see the package
docstring). Every import of a module of the package, at any depth (imports
inside functions too, and module names given as strings), is checked by the
functions that ``python -m scooter layers`` prints with
(:mod:`scooter.faces.layers`).
"""
import shutil
import subprocess
import sys

import scooter
from scooter.faces import layers

GRAPH = layers.import_graph()


def test_every_module_has_a_layer():
    assert layers.modules(), "no module found"
    missing = [m for m in layers.modules() if layers.layer_of(m) is None]
    assert missing == []
    # a module directly in scooter/ other than __init__ and __main__ belongs to no layer
    assert sorted(p.name for p in layers.ROOT.glob("*.py")) == ["__init__.py", "__main__.py"]
    assert set(scooter.LAYERS) == {p.name for p in layers.ROOT.iterdir()
                                   if (p / "__init__.py").is_file()}


def test_no_module_imports_one_above_it():
    assert layers.upward_imports(GRAPH) == []


def test_the_graph_sees_every_kind_of_import():
    """Module level, function level, ``from .. import name`` and a module named in a string."""
    assert "backends.integration" in GRAPH["analysis.simulate"]        # module level
    assert "analysis.control" in GRAPH["analysis.simulate"]            # inside a function
    assert "toolkit.cache" in GRAPH["backends.numba_backend"]          # from ..toolkit import cache
    assert "backends.numba_backend" in GRAPH["backends"]               # "scooter.backends...:X"
    assert "faces.stability_cli" in GRAPH["faces.cli"]                 # the CLI's plugin table
    assert "__init__" not in GRAPH["analysis.simulate"]                # only __version__ is read


def test_the_generic_layers_name_no_vehicle():
    """Code generation, backends and the stepping loop know a DerivedModel only:
    no module of the backends or the toolkit (the registry included) imports a model."""
    generic = [m for m in GRAPH if m.startswith(("backends", "toolkit"))]
    assert {"backends", "backends.numba_backend", "toolkit.system"} <= set(generic)
    for module in generic:
        vehicle = {t for t in GRAPH[module] if t.split(".")[0] not in ("toolkit", "backends")}
        assert vehicle == set(), module


def test_the_drawing_lists_exactly_the_modules_there_are():
    drawn = layers.drawn_modules()
    existing = set(layers.modules()) - set(scooter.LAYERS) - {"__init__", "__main__"}
    assert set(drawn) == existing
    assert all(drawn[m] == layers.layer_of(m) for m in drawn)


def test_the_drawing_check_would_see_a_missing_or_extra_module():
    doc = scooter.__doc__
    assert "  sweeps  " in doc
    assert "analysis.sweeps" not in layers.drawn_modules(doc.replace("  sweeps  ", "  "))
    assert "analysis.ghost" in layers.drawn_modules(doc.replace("  sweeps  ", "  sweeps  ghost  "))


def test_an_upward_import_in_a_copy_is_reported(tmp_path):
    """Plant upward imports (module level, in a function, by a string) in a copy of the package."""
    copy = tmp_path / "scooter"
    shutil.copytree(layers.ROOT, copy, ignore=shutil.ignore_patterns("__pycache__"))
    assert layers.upward_imports(layers.import_graph(copy)) == []
    kin = copy / "toolkit" / "kinematics.py"
    kin.write_text(kin.read_text() + "\n\ndef _bad():\n    from ..analysis import sweeps\n")
    codegen = copy / "backends" / "codegen.py"
    codegen.write_text(codegen.read_text() + "\nfrom scooter.models.model import COORDINATES\n")
    model = copy / "models" / "model.py"
    model.write_text(model.read_text() + '\n_PLOTS = "scooter.faces.plotting"\n')
    upward = layers.upward_imports(layers.import_graph(copy))
    assert upward == ["models.model (layer 1) imports faces.plotting (layer 4)",
                      "toolkit.kinematics (layer 0) imports analysis.sweeps (layer 3)"]
    graph = layers.import_graph(copy)
    assert "models.model" in graph["backends.codegen"]    # downward: allowed by the layers ...
    vehicle = {t for t in graph["backends.codegen"]
               if t.split(".")[0] not in ("toolkit", "backends")}
    assert vehicle == {"models.model"}                    # ... but it names a vehicle


def test_layers_command_prints_each_module_once():
    out = subprocess.run([sys.executable, "-m", "scooter", "layers"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[-1] == "upward imports: none"
    listed = [line.split()[0] for line in lines if line.startswith("  ")]
    assert sorted(listed) == sorted(layers.modules())
    assert [line for line in lines if line.startswith("layer ")] == [
        "layer 4: faces", "layer 3: analysis", "layer 2: backends", "layer 1: models",
        "layer 0: toolkit"]
    row = next(line for line in lines if line.split()[0] == "backends.numba_backend")
    assert row.split("->")[1].strip().split(", ") == sorted(GRAPH["backends.numba_backend"])
