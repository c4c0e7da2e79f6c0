"""The second compile process of the fast backend (book chapter 10, *The cold start*).

On two or more cores the backend compiles the integrator ``dopri5`` and
``evaluate`` (:data:`SECOND_ENTRIES`) in a second Python process
(:func:`second_process`) while it compiles the other entry points itself; both
share numba's cache folder. :func:`entry_calls` makes
numba compile (or load) each entry point.

The backend waits for it at most :func:`second_process_wait` seconds (scaled to
the compile time; ``SCOOTER_SECOND_PROCESS_WAIT=SECONDS`` caps it, for a test of
a hung process) and stops it with :func:`stop_second_process`, which lets it
remove its temporary files (SIGTERM, as when the backend itself is stopped by
Ctrl-C or SIGTERM), issue 22.3.
"""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np

from . import native as _native
from .compiled_cache import _import_path, _register_locator
from .numba_kernels import rk45_tables
from .numba_module import (NATIVE_PIECES, native_binary_path, native_module_ir, native_symbol,
                           optimisation_level)

__all__ = ["entry_calls", "parallel_compile", "second_process", "compile_in_this_process",
           "SECOND_PROCESS_TIMEOUT", "second_process_wait", "stop_second_process",
           "WAIT_VARIABLE", "SECOND_ENTRIES"]

#: What the second process compiles, in this order: the integrator (which calls the
#: right-hand side by address, so its compile is short) and then ``evaluate``, whose
#: callees the first process has by then put into the cache (it compiles ``rhs_c``,
#: the same call tree, meanwhile). The first process compiles everything else.
SECOND_ENTRIES = ("dopri5", "evaluate")


def entry_calls(mod) -> dict:
    """``{name: call}``: a call of each entry point of the generated module ``mod``
    with arguments of the types used at run time, which makes numba compile it (or
    load it from its cache). ``rhs_c`` is the backend's :class:`CFuncEntry` (in the
    backend's process only); ``dopri5`` is called with nothing to integrate, so the
    address of its right-hand side is never used."""
    n, m = mod.N, mod.M
    q, y = np.zeros(n), np.zeros(2 * n)
    p, u = np.ones(mod.NP), np.zeros(mod.NU)
    k, npoints = mod.NBODIES, mod.NPOINTS
    spec = np.array([0.0, -1.0, -1.0, 0.0, 0.0, -1.0, 1.0])
    RK = rk45_tables()
    bufs = {}

    def buf():
        if "buf" not in bufs:
            bufs["buf"] = np.zeros(mod.buffer_size())
        return bufs["buf"]

    return {
        "buffer_size": lambda: mod.buffer_size(),
        "rhs_c": lambda: mod.rhs_c(),
        "inputs_at": lambda: mod.inputs_at(0.0, y, spec, u.copy()),
        "outputs": lambda: mod.outputs(q, p, np.zeros((k, 3)), np.zeros((k, 3, 3)),
                                       np.zeros((npoints, 3)), np.zeros(1)),
        "evaluate": lambda: mod.evaluate(0.0, y, p, u, 50.0, 50.0, buf(), 2, y.copy()),
        "dopri5": lambda: mod.dopri5(
            1, 0.0, 0.0, y.copy(), y.copy(), np.zeros(m), np.zeros(5), np.zeros(5, np.int64),
            p, spec, 50.0, 50.0, 1e-3, 1e-6, 1.0, 1.0, -np.ones(5), np.zeros(1), np.zeros(2),
            np.zeros((2, 2 * n)), np.ones(3), *RK, buf(), 0),
    }


#: How long the backend waits for the second compiling process before compiling itself:
#: ``SECOND_PROCESS_FACTOR`` times what the backend took for the other entry points
#: meanwhile (the normal compile time on this machine), at least ``SECOND_PROCESS_MIN_WAIT``
#: seconds and at most ``SECOND_PROCESS_TIMEOUT`` (a hung or stopped process, issue 22.3).
SECOND_PROCESS_FACTOR = 4.0
SECOND_PROCESS_MIN_WAIT = 60.0
SECOND_PROCESS_TIMEOUT = 900


#: The environment variable that caps the wait (seconds, in (0, SECOND_PROCESS_TIMEOUT]).
WAIT_VARIABLE = "SCOOTER_SECOND_PROCESS_WAIT"


def second_process_wait(elapsed) -> float:
    """Seconds to wait for the second process, ``elapsed`` s after it was started.

    ``$SCOOTER_SECOND_PROCESS_WAIT`` (seconds), when set, caps it; ``ValueError``
    (one line) for a value that is not a number of seconds in (0, 900].
    """
    wait = min(SECOND_PROCESS_TIMEOUT, max(SECOND_PROCESS_MIN_WAIT,
                                           SECOND_PROCESS_FACTOR * elapsed))
    raw = os.environ.get(WAIT_VARIABLE, "").strip()
    if raw:
        try:
            cap = float(raw)
        except ValueError:
            cap = math.nan
        if not (0 < cap <= SECOND_PROCESS_TIMEOUT):
            raise ValueError(f"{WAIT_VARIABLE} must be a number of seconds in (0, "
                             f"{SECOND_PROCESS_TIMEOUT}], got {raw!r}")
        wait = min(wait, cap)
    return wait


#: How long a stopped second process may take to remove its temporaries before it is killed.
STOP_GRACE = 5.0


def stop_second_process(proc) -> None:
    """Stop the second process ``proc`` (a ``Popen``) and reap it.

    SIGTERM first (and SIGCONT, should it be stopped), which it handles by
    leaving numba's save of the moment to finish (no temporary is left); SIGKILL
    after :data:`STOP_GRACE` seconds.
    """
    if proc.poll() is not None:
        return
    try:
        proc.terminate()
        os.kill(proc.pid, signal.SIGCONT)
    except OSError:
        pass
    try:
        proc.wait(timeout=STOP_GRACE)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def parallel_compile() -> bool:
    """Whether a second process may compile the integrator: two cores or more, and not
    switched off with ``SCOOTER_PARALLEL_COMPILE=0``."""
    if os.environ.get("SCOOTER_PARALLEL_COMPILE", "1").strip().lower() in ("0", "no", "off",
                                                                          "false"):
        return False
    return (os.cpu_count() or 1) >= 2 and bool(sys.executable)


def second_process(path: Path, key: str, entry: str):
    """Start ``python -c`` compiling ``entry`` (names separated by commas) of the module at
    ``path`` into numba's cache.

    The process shares the cache folder; numba writes its files under temporary names
    and renames them, so the two processes never see half a file. Returns the
    ``Popen`` object, or None if it cannot be started.
    """
    root = str(Path(__file__).resolve().parents[2])
    code = ("import sys\n"
            f"sys.path.insert(0, {root!r})\n"
            "from scooter.backends.parallel_compile import compile_in_this_process\n"
            f"sys.exit(compile_in_this_process({str(path)!r}, {key!r}, {entry!r}))\n")
    try:
        return subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return None


def compile_in_this_process(path, key, entry) -> int:
    """The second process's work (:func:`second_process`): load the generated module at
    ``path`` and its native pieces, and compile ``entry`` (names separated by commas, in
    order) into numba's cache; 0 if done."""
    path = Path(path)
    signal.signal(signal.SIGTERM, _on_sigterm)       # stopped: exit, no temporary left
    _register_locator()
    mod = _import_path(path, path.stem)
    if getattr(mod, "NATIVE", False):
        symbols = [native_symbol(key, name) for name in NATIVE_PIECES]
        _native.load_or_build(native_binary_path(path),
                              lambda: native_module_ir(path.read_text(), key)[0],
                              symbols, write=False)
    calls = entry_calls(mod)
    with optimisation_level(mod.KERNEL_OPT):
        for name in entry.split(","):
            calls[name]()
    return 0


def _on_sigterm(signum, frame):
    raise SystemExit(128 + signum)
