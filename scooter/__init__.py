"""scooter: multibody dynamics of the electric kick scooter, the package behind the book.

Layers (book chapter 10). A module imports only modules of its own layer or
below; a model-specific piece (the dependent coordinates, the starting guess,
the fall checks, the scenarios) is data a model hands down
(:class:`scooter.system.ModelData`), so the layers under the models never name
a vehicle (``tests/test_layers.py`` checks both)::

    4 faces         plotting  animation  widgets  bench  bench_peers  book  cli
                        |
    3 simulation    simulate  stability  sweeps  control
      and analysis      |
    2 backends and  backends (base, lambdify, numba)  codegen  integration
      code generation   |
    1 models        model  parameters  bicycle  disc  initial  scenarios
                        |      catalog
    0 toolkit       kinematics  newton_euler  constraints  wheels  system
                    cache  atomic  errors

The arrows point down: ``simulate`` uses ``backends`` and ``model``; the
numba backend uses ``codegen``, ``integration`` and ``cache``, and knows only
a ``DerivedModel``.

Quick start::

    from scooter import simulate
    result = simulate("motor")
    print(result.summary())
"""
__version__ = "0.1.0"

#: The layer of every module (see above); ``tests/test_layers.py`` reads it.
LAYERS = {
    **dict.fromkeys(("kinematics", "newton_euler", "constraints", "wheels", "system", "cache",
                     "atomic", "errors"), 0),
    **dict.fromkeys(("parameters", "model", "bicycle", "disc", "initial", "scenarios",
                     "catalog"), 1),
    **dict.fromkeys(("backends", "codegen", "integration"), 2),
    **dict.fromkeys(("simulate", "stability", "sweeps", "control"), 3),
    **dict.fromkeys(("plotting", "animation", "widgets", "bench", "bench_peers", "book", "cli",
                     "__main__", "__init__"), 4),
}

from .parameters import Parameters  # noqa: E402


def simulate(*args, **kwargs):
    """Shortcut for :func:`scooter.simulate.simulate` (imported lazily)."""
    from .simulate import simulate as _simulate
    return _simulate(*args, **kwargs)


__all__ = ["Parameters", "simulate", "__version__"]
