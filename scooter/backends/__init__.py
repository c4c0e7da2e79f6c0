"""Pluggable backends: a registry of ways to turn the derived model into numbers.

Book chapter 10 (*Backends and performance*). A backend is made by a factory
``factory(model, **options) -> Backend`` (see :class:`~scooter.backends.base.Backend`
for the contract). Built in:

* ``lambdify`` -- readable: ``sympy.lambdify`` pieces assembled in plain numpy,
  line by line as the book writes the equations.
* ``numba`` -- fast (the default): generated source with common subexpressions,
  ``numba.njit`` kernels that assemble ``M, Q, Qv, D`` numerically and solve the
  augmented system, and a compiled Dormand-Prince 5(4) integrator; the generated
  module and the compiled code are cached on disk.

Add your own without editing the package::

    from scooter.backends import register_backend
    register_backend("mine", MyBackend)      # MyBackend(model, **options)
"""
from __future__ import annotations

import importlib
import inspect
import threading

from .base import Backend

__all__ = ["Backend", "register_backend", "available_backends", "get_backend", "resolve_backend",
           "DEFAULT_BACKEND"]

_FACTORIES: dict = {}
_INSTANCES: dict = {}
_BUILD_LOCK = threading.RLock()
DEFAULT_BACKEND = "numba"


def register_backend(name: str, factory, *, replace: bool = False) -> None:
    """Register ``factory(model, **options) -> Backend`` under ``name``.

    ``factory`` may also be a string ``"module:attribute"``, imported on first
    use (so that an optional dependency is imported only when chosen).
    """
    if not isinstance(name, str) or not name:
        raise ValueError("backend name must be a non-empty string")
    if name in _FACTORIES and not replace:
        raise ValueError(f"backend {name!r} is registered already (pass replace=True to replace it)")
    if not (callable(factory) or isinstance(factory, str)):
        raise TypeError("factory must be callable or a 'module:attribute' string")
    _FACTORIES[name] = factory
    for key in [k for k in _INSTANCES if k[0] == name]:
        del _INSTANCES[key]


def available_backends() -> list:
    """Names of the registered backends."""
    return list(_FACTORIES)


def _factory(name):
    if name not in _FACTORIES:
        raise ValueError(f"unknown backend {name!r}; available backends: "
                         f"{', '.join(available_backends())}")
    factory = _FACTORIES[name]
    if isinstance(factory, str):
        module, attr = factory.split(":")
        factory = getattr(importlib.import_module(module), attr)
        _FACTORIES[name] = factory
    return factory


def _accepts_progress(factory) -> bool:
    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):
        return False
    return any(p.name == "progress" or p.kind is p.VAR_KEYWORD for p in params)


def get_backend(name: str = DEFAULT_BACKEND, model=None, progress=None, **options) -> Backend:
    """The backend ``name`` for ``model`` (a ``DerivedModel``), built once per process.

    The backends layer knows no vehicle, so the model is always given, e.g.
    ``get_backend("numba", scooter.models.model.scooter_model())``.

    ``progress`` (print build messages) is passed to factories that accept it; it
    is not part of the identity of the instance, so a quiet and a verbose call
    share one backend. Safe to call from several threads: one build, one instance,
    and the built-in backends keep their scratch per thread.
    """
    factory = _factory(name)
    if model is None or not hasattr(model, "key"):
        raise ValueError(f"get_backend({name!r}, model): model must be a DerivedModel (for "
                         "the scooter: scooter.models.model.scooter_model()), got "
                         f"{type(model).__name__}")
    key = (name, model.key, tuple(sorted(options.items())))
    with _BUILD_LOCK:  # threads asking at once share one build
        if key not in _INSTANCES:
            if progress is not None and _accepts_progress(factory):
                options = dict(options, progress=progress)
            _INSTANCES[key] = factory(model, **options)
        return _INSTANCES[key]


def resolve_backend(backend, model, progress=None) -> Backend:
    """``backend`` itself if it is a :class:`Backend` built for ``model``, else :func:`get_backend`.

    Lets a caller hand :func:`scooter.simulate.simulate` an instance built with
    options (``NumbaBackend(model, native=False)``) instead of a name.
    """
    if isinstance(backend, Backend):
        if backend.model.key != model.key:
            raise ValueError(f"backend was built for model {backend.model.name!r}, not for "
                             f"{model.name!r}")
        return backend
    if not isinstance(backend, str):
        raise ValueError(f"backend must be a backend name or a Backend instance, not "
                         f"{type(backend).__name__}; available backends: "
                         f"{', '.join(available_backends())}")
    return get_backend(backend, model, progress=progress)


register_backend("lambdify", "scooter.backends.lambdify_backend:LambdifyBackend")
register_backend("numba", "scooter.backends.numba_backend:NumbaBackend")
