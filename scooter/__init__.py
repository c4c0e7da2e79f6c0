"""scooter: multibody dynamics of the electric kick scooter, the package behind the book.

Layers (book chapter 10), one sub-package each. A module imports only modules
of its own layer or below; a model-specific piece (the dependent coordinates,
the starting guess, the fall checks, the scenarios) is data a model hands
down (:class:`scooter.toolkit.system.ModelData`), so the layers under the
models never name a vehicle. No two modules import each other, at any
remove (imports inside functions included). ``tests/test_layers.py`` checks
all three, and that this drawing lists exactly the modules there are; ``python -m scooter layers``
prints which module imports which, read from the code::

    4 faces/     plotting  animation  widgets  bench  bench_peers  book  cli
                 simulation_options  stability_cli  stability_plots  control_cli
                 control_plots  layers  explorers
                     |
    3 analysis/  simulate  sweeps  run  explorer_grids  result_cache
                 control/  state_space  design  controllers
                 stability/  complex_step  steady_running  reduced  linearisation
                 modes  benchmark  tracking  pencil  nonlinear  shapes
                     |
    2 backends/  base  lambdify_backend  numba_backend  numba_kernels  numba_module
                 compiled_cache  parallel_compile  codegen  native  integration
                     |
    1 models/    parameters  model  bicycle  disc  initial  scenarios  catalog
                 control_law
                     |
    0 toolkit/   kinematics  newton_euler  constraints  wheels  system  cache
                 atomic  errors

The arrows point down: ``analysis.run`` uses ``backends``, ``models.model``
and the controller as data (``models.control_law``); ``analysis.simulate``
designs a named controller (``analysis.control``, above the linearisation of
``analysis.stability``, whose nonlinear check uses ``analysis.run``) and hands
it to the run. The numba backend (the class) uses ``numba_module`` (the
generated module's text, from ``codegen``, ``native`` for its pieces straight
to LLVM and ``numba_kernels``), ``compiled_cache`` (manifest, checksums,
locator), ``parallel_compile`` (the second compile process), ``integration``
and ``toolkit.cache``, and knows only a ``DerivedModel``. This file and
``__main__`` (``python -m scooter``) are faces.

Quick start::

    from scooter import simulate
    result = simulate("motor")
    print(result.summary())
"""
__version__ = "0.1.0"

import os as _os  # noqa: E402

# sympy keeps the results of its operations in LRU caches of SYMPY_CACHE_SIZE entries
# (1000 by default), sized when sympy is first imported. The scooter's derivation
# differentiates the same large subexpressions again and again; with 50 000 entries
# it takes 3.2 s instead of 4.7 s, for about 3 MB more memory (book chapter 10, *Where
# the cold start goes*). A value the user sets wins; so does an earlier import of sympy.
_os.environ.setdefault("SYMPY_CACHE_SIZE", "50000")

#: The layer of each sub-package, bottom up (see above); a module's layer is its
#: sub-package's. ``tests/test_layers.py`` and ``python -m scooter layers`` read it.
LAYERS = {"toolkit": 0, "models": 1, "backends": 2, "analysis": 3, "faces": 4}

from .models.parameters import Parameters  # noqa: E402


def simulate(*args, **kwargs):
    """Shortcut for :func:`scooter.analysis.simulate.simulate` (imported lazily)."""
    from .analysis.simulate import simulate as _simulate
    return _simulate(*args, **kwargs)


__all__ = ["Parameters", "simulate", "__version__"]
