"""Results cached on disk by the content of what computes them (book sections 9.1, 9.8, 11.10).

A linearisation (:func:`scooter.analysis.stability.linearise`), a state space
(:func:`scooter.analysis.control.state_space`) and the explorers' grids
(:mod:`scooter.analysis.explorer_grids`) are stored in the package's cache
(:mod:`scooter.toolkit.cache`: JSON text, written atomically, its checksum verified
on every read) under a key made of

* the sources of the computing layers (toolkit, models, backends, analysis), so that
  any change of the package's equations, parameters or numerics makes a new key;
* the versions of the numerical libraries (numpy, scipy, sympy, numba);
* the arguments (model, parameter values, speed or grid) and, for the grids, the
  source of the functions that compute them.

A cached result is the same numbers as a fresh computation (floats are stored
exactly: JSON keeps every digit of their shortest repr); an entry that cannot be
decoded is removed with one line and recomputed.
"""
from __future__ import annotations

import hashlib
import inspect
import math
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..toolkit import cache

__all__ = ["code_digest", "cached", "disabled", "to_json", "from_json"]

_ROOT = Path(__file__).resolve().parent.parent
_LAYERS = ("toolkit", "models", "backends", "analysis")
_LIBRARIES = ("numpy", "scipy", "sympy", "numba")
_DIGEST: dict = {}
_OFF = [0]          # depth of :func:`disabled` blocks


def _sources():
    """The computing layers' ``.py`` files with their size and modification time."""
    out = []
    for layer in _LAYERS:
        for folder, dirs, files in os.walk(_ROOT / layer):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for name in sorted(files):
                if name.endswith(".py"):
                    path = Path(folder) / name
                    st = path.stat()
                    out.append((path, st.st_size, st.st_mtime_ns))
    return tuple(out)


def _library_versions():
    from importlib import metadata
    out = []
    for name in _LIBRARIES:
        try:
            out.append(f"{name}={metadata.version(name)}")
        except metadata.PackageNotFoundError:
            out.append(f"{name}=none")
    return ",".join(out)


def code_digest(functions=()) -> str:
    """SHA-256 of the computing layers' sources, the libraries' versions and the source
    of ``functions``.

    The files' digest is recomputed when one of them changes size or modification
    time (a reader editing the package gets new keys), else reused: a call costs a
    few hundred ``stat``.
    """
    files = _sources()
    if _DIGEST.get("files") != files:
        h = hashlib.sha256(_library_versions().encode())
        for path, _size, _mtime in files:
            h.update(b"\0" + path.relative_to(_ROOT).as_posix().encode() + b"\0")
            h.update(path.read_bytes())
        _DIGEST.update(files=files, digest=h.hexdigest())
    if not functions:
        return _DIGEST["digest"]
    h = hashlib.sha256(_DIGEST["digest"].encode())
    for fn in functions:
        h.update(inspect.getsource(fn).encode())
    return h.hexdigest()


@contextmanager
def disabled():
    """Within the block every result is computed afresh: nothing is read from the cache or
    written to it (a test's fresh computation, a timing)."""
    _OFF[0] += 1
    try:
        yield
    finally:
        _OFF[0] -= 1


def cached(kind, parts, compute, use_cache=True, functions=(), *, encode=None, decode=None):
    """``compute()``, stored in the package's cache under the content of the code and ``parts``.

    ``functions``: further functions whose source decides the result. ``encode``
    turns the result into JSON-able values (dicts of arrays, lists, numbers, strings;
    by default the result is such), ``decode`` back (the default returns them as
    they are). A miss returns the decoded stored form, so that a hit and a miss give
    the same types and the same numbers.
    """
    if not use_cache or _OFF[0]:
        return compute()
    encode = encode or (lambda x: x)
    decode = decode or (lambda x: x)
    key = cache.content_key(kind, code_digest(functions), *parts)
    hit = cache.load(kind, key)
    if hit is not None:
        try:
            return decode(from_json(hit))
        except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
            cache.discard(kind, key, f"does not hold a {kind} ({type(exc).__name__}: "
                          f"{str(exc)[:60]})")
    data = to_json(encode(compute()))
    cache.store(kind, key, data)
    return decode(from_json(data))


def to_json(obj):
    """``obj`` as JSON values (the cache stores text, never pickles): arrays become
    ``{"ndarray": shape, "dtype": ..., "data": flat list}``, non-finite floats the strings
    ``"nan"``, ``"inf"``, ``"-inf"``; tuples become lists."""
    if isinstance(obj, np.ndarray):
        flat = obj.ravel().tolist()
        if obj.dtype.kind == "f":
            flat = [to_json(float(x)) for x in flat]
        elif obj.dtype.kind == "c":
            flat = [[to_json(z.real), to_json(z.imag)] for z in map(complex, flat)]
        elif obj.dtype.kind == "O":
            flat = [to_json(x) for x in flat]
        return {"ndarray": list(obj.shape), "dtype": obj.dtype.str, "data": flat}
    if isinstance(obj, dict):
        return {str(k): to_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_json(v) for v in obj]
    if isinstance(obj, np.generic):
        return to_json(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return repr(obj)
    if isinstance(obj, complex):
        return {"complex": [to_json(obj.real), to_json(obj.imag)]}
    return obj


def from_json(obj):
    """The inverse of :func:`to_json`."""
    if isinstance(obj, dict):
        if set(obj) == {"ndarray", "dtype", "data"}:
            dtype = np.dtype(obj["dtype"])
            flat = obj["data"]
            if dtype.kind == "c":
                flat = [complex(float(z[0]), float(z[1])) for z in flat]
            elif dtype.kind == "f":
                flat = [float(x) for x in flat]
            elif dtype.kind == "O":
                out = np.empty(len(flat), dtype=object)
                out[:] = [from_json(x) for x in flat]
                return out.reshape(obj["ndarray"])
            return np.array(flat, dtype=dtype).reshape(obj["ndarray"])
        if set(obj) == {"complex"}:
            return complex(*(from_json(v) for v in obj["complex"]))
        return {k: from_json(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [from_json(v) for v in obj]
    if obj in ("nan", "inf", "-inf"):
        return float(obj)
    return obj
