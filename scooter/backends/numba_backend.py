"""The fast backend: generated straight-line code and numba kernels (book section 10.3).

What the readable backend (:mod:`~scooter.backends.lambdify_backend`) does with
numpy calls, this one does in a single compiled module, in three layers:

1. **Generated pieces** (:mod:`scooter.backends.codegen`): ``eval_dynamics`` writes the
   non-zero entries of the body-level stacks ``L, l qd, Mhat, Qhat, Qhat_v`` and
   the constraint terms ``C, D, E, Ddot qd, Edot``; ``eval_outputs`` writes the
   CG positions, rotations, named points and potential energy. Common
   subexpressions are shared across all pieces.
2. **Numerical assembly** (the kernels below, compiled with ``numba.njit``):
   ``M = L^T Mhat L`` and ``Q + Qv = L^T (Qhat + Qhat_v - Mhat l qd)`` summed over
   the non-zeros only, the augmented matrix ``[[M, D^T], [D, 0]]`` with the
   Baumgarte right-hand side, and a dense LU solve with partial pivoting.
3. **A compiled integrator**: Dormand-Prince 5(4) with exactly the step-size
   control, initial step and dense output of ``scipy.integrate.RK45``, and the
   fall events of :func:`scooter.backends.integration.integrate_scipy`, so that a whole run
   stays in machine code. ``simulate(..., integrator="scipy")`` still steps
   ``scipy.integrate.RK45`` with this backend's right-hand side.

The kernels are ordinary Python functions (listed in :data:`KERNELS`); their
source is copied, with the generated pieces, into one module file in the cache
folder (:func:`scooter.toolkit.cache.cache_dir`), keyed by the model's content, the
generator, the kernels' text and the numba version. numba's ``cache=True``
then keeps the compiled machine code beside it, so a second process loads
everything in well under a second. A module file whose checksum does not
match is regenerated; compiled code that fails to load is recompiled.

Thread safety: every thread gets its own scratch buffer (made on its first
call) and every compiled run its own, so one instance may be shared by threads.
"""
from __future__ import annotations

import ast
import errno
import math
import shutil
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import numpy as np

from ..toolkit import cache
from . import native as _native
from .base import Backend
from .codegen import math_imports as codegen_math_imports
from .compiled_cache import (_entry_points_recorded, _held, _import_path, _no_saving,
                             _register_locator, _writable, discard_unverified, drop_compiled,
                             in_the_way, unverified_compiled, write_manifest)
from .numba_kernels import KERNELS, rhs_c_signature, rk45_tables
from .numba_module import (_IR_MEMO, MODULE_PREFIX, NATIVE_PIECES, _arg_kinds, _sizes,
                           ensure_module_file, generated_module_path, kernel_opt, module_key,
                           module_text, native_binary_path, native_module_ir,
                           native_requested, native_symbol, optimisation_level, piece_shapes,
                           temporary_module)
from .parallel_compile import SECOND_PROCESS_TIMEOUT as _SECOND_PROCESS_TIMEOUT
from .parallel_compile import SECOND_ENTRIES, entry_calls
from .parallel_compile import second_process_wait
from .parallel_compile import parallel_compile as _parallel_compile
from .parallel_compile import second_process as _second_process
from .parallel_compile import stop_second_process

__all__ = ["NumbaBackend", "KERNELS", "generated_module_path", "ensure_module_file", "module_key",
           "module_text", "MODULE_PREFIX"]

_SECOND_NAMES = ", ".join(SECOND_ENTRIES[:-1]) + " and " + SECOND_ENTRIES[-1]

#: Errors of a write into a cache that filled up, went read-only or lost its rights:
#: the build goes on without saving (issue 22.2).
_SAVE_ERRNOS = (errno.ENOSPC, errno.EROFS, errno.EDQUOT, errno.EACCES, errno.EPERM, errno.EFBIG)


class _Workspace:
    """One thread's scratch arrays: the flat buffer and its views, and the output arrays."""

    def __init__(self, mod, n, k, npoints):
        # the kernels' layout of the buffer, run by Python (numpy views): the kernels'
        # compiled workspace is a helper, with no Python wrapper of 15 arrays to compile
        self.buf = np.zeros(mod.buffer_size())
        (self.L, self.lqd, self.Mhat, self.Qhat, self.Qhat_v, self.r, self.C, self.D, self.E,
         self.Ddot_qd, self.Edot, self.Mq, self.fq, self.A,
         self.x) = mod.workspace.py_func(self.buf)
        self.pos = np.zeros((k, 3))
        self.rot = np.zeros((k, 3, 3))
        self.pts = np.zeros((npoints, 3))
        self.pot = np.zeros(1)
        self.dy = np.zeros(2 * n)


class CFuncEntry:
    """The C-callable right-hand side ``rhs_c`` of a generated module, as an entry point.

    Compiled (or loaded from numba's cache) when called, with ``numba.cfunc`` and
    :func:`~scooter.backends.numba_kernels.rhs_c_signature`; it looks like a numba
    dispatcher to the build (``signatures``, ``stats.cache_hits``, ``_cache``,
    ``disable_compile``). ``address`` is what ``dopri5`` calls.
    """

    def __init__(self, mod):
        from numba.core import sigutils
        from numba.core.ccallback import CFunc
        self.cfunc = CFunc(mod.rhs_c, sigutils.normalize_signature(rhs_c_signature()),
                           locals={}, options={"error_model": "numpy"})
        self.cfunc.enable_caching()
        self._cache = self.cfunc._cache

    @property
    def signatures(self):
        return [self.cfunc._sig] if self.cfunc.address else []

    @property
    def stats(self):
        return types.SimpleNamespace(cache_hits=self.cfunc.cache_hits)

    @property
    def address(self) -> int:
        return self.cfunc.address

    def __call__(self):
        if not self.cfunc.address:
            self.cfunc.compile()

    def disable_compile(self):
        """Nothing to disable: its one signature is fixed."""


class NumbaBackend(Backend):
    """Generated code compiled with numba; see the module docstring (book section 10.3).

    Parameters
    ----------
    model : DerivedModel
    progress : bool
        Print what is generated and compiled (to stderr).
    native : bool, optional
        Compile the generated pieces straight to LLVM (:mod:`~scooter.backends.native`)
        or, with False, with numba like the kernels; default: :func:`native_requested`.
        The attribute ``native`` says which was done (a piece the translator does
        not know makes it False).
    opt : int, optional
        LLVM's optimisation level (0-3) for the numba kernels; default:
        :func:`~scooter.backends.numba_module.kernel_opt` (``NUMBA_OPT`` if set,
        else :data:`~scooter.backends.numba_module.KERNEL_OPT`). Part of the cache key.
    """

    name = "numba"

    def __init__(self, model, progress: bool = True, native=None, opt=None):
        super().__init__(model)
        start = time.perf_counter()
        self._say = _say_factory(progress, start)
        self._native_wanted = native_requested(native)
        #: LLVM's optimisation level of the numba kernels (the native pieces keep numba's).
        self.opt = kernel_opt(opt)
        self._key = module_key(model, self._native_wanted, self.opt)
        self.module_path = generated_module_path(model, self._native_wanted, self.opt)
        self._mod = self._load_module(model)
        if not isinstance(self._mod.rhs_c, CFuncEntry):
            entry = CFuncEntry(self._mod)
            entry._cache.save_overload = ((lambda sig, data: None)
                                          if self._cache_mode == "read-only"
                                          else _held(entry._cache.save_overload))
            self._mod.rhs_c = entry
        t_module = time.perf_counter()
        helper = self._start_second_process()   # it starts Python while this one goes on
        try:
            self._load_native()
        except BaseException:
            if helper is not None:
                stop_second_process(helper)
            raise
        t_native = time.perf_counter()
        self._point_names = list(model.points)
        self._compile_entry_points(helper)
        self._tls = threading.local()
        self._n2 = 2 * self.n
        self._rhs_address = self._mod.rhs_c.address
        self._evaluate = self._mod.evaluate
        self.build_seconds = time.perf_counter() - start
        #: Where the build went (s): the module (generated, or read) and imported; the
        #: native pieces (compiled, or loaded); the numba entry points (compiled, or
        #: loaded). ``make bench`` reports them for the cold and the warm start.
        self.build_phases = {"module_s": t_module - start, "native_s": t_native - t_module,
                             "numba_s": start + self.build_seconds - t_native}
        self._say(f"ready in {self.build_seconds:.1f} s")

    # -- building --------------------------------------------------------------------------
    def _load_module(self, model):
        """Write (if needed), verify and import the generated module.

        Three cases: a writable cache folder (compiled files that fail their
        checksum are discarded first); a read-only folder whose compiled code is
        complete and verified (used as it is, numba's saving switched off); and
        anything else (no folder, read-only and incomplete, an entry in the way):
        the module goes to a temporary folder removed at exit, so the run works
        but nothing is cached.
        """
        path = self.module_path
        name = path.stem
        self._cache_mode = "writable"
        if name in sys.modules and getattr(sys.modules[name], "KEY", None) == self._key:
            return sys.modules[name]
        _register_locator()
        problem = None
        root = path.parent.parent
        if not cache.usable(root):   # said in one line: a file, a broken link, not creatable
            self._cache_mode = "temporary"   # (cache_dir, issue 22.15), untrusted (22.14)
            self.module_path = path = temporary_module(model, self._key, self._native_wanted,
                                                       self.opt)
            return _import_path(path, name)
        try:
            ensure_module_file(model, path, self._key, self._say, self._native_wanted, self.opt)
        except OSError as exc:
            problem = f"cannot write {path} ({exc.strerror or type(exc).__name__})"
        if problem is None:
            problem = in_the_way(path)        # a foreign entry at one of scooter's names
        if problem is None and _writable(path.parent) and (
                not (path.parent / "__pycache__").exists()
                or _writable(path.parent / "__pycache__")):
            discard_unverified(path)
            stuck = unverified_compiled(path)
            if not stuck:
                return _import_path(path, name)
            problem = f"cannot remove {stuck[0]} (a folder in the way?)"
        if problem is None:
            if not unverified_compiled(path) and _entry_points_recorded(path):
                print(f"scooter: cache folder {path.parent} is read-only: using its verified "
                      "compiled code as it is (nothing new will be cached)", file=sys.stderr)
                self._cache_mode = "read-only"
                module = _import_path(path, name)
                _no_saving(module)
                return module
            problem = f"{path.parent} is read-only and its compiled code is incomplete"
        print(f"scooter: {problem}: compiling in a temporary folder; nothing will be cached",
              file=sys.stderr)
        self._cache_mode = "temporary"
        self.module_path = path = temporary_module(model, self._key, self._native_wanted,
                                                   self.opt)
        return _import_path(path, name)

    def native_path(self) -> Path:
        """The cached machine code of the native pieces, for this processor."""
        return native_binary_path(self.module_path)

    def _load_native(self):
        """Publish the machine code of the native pieces (cached or compiled now).

        Before any numba function of the module runs: their code calls it by name.
        """
        self.native = bool(getattr(self._mod, "NATIVE", False))
        if not self.native:
            return
        symbols = [native_symbol(self._key, name) for name in NATIVE_PIECES]
        if all(_native.published(s) for s in symbols):
            return
        t0 = time.perf_counter()

        def build():
            self._say("compiling the generated pieces straight to machine code (LLVM) ...")
            ir = _IR_MEMO.pop(self._key, None)
            if ir is None:
                ir = native_module_ir(self.module_path.read_text(), self._key)[0]
            return ir

        _addresses, loaded = _native.load_or_build(
            self.native_path(), build, symbols, say=self._say,
            write=self._cache_mode != "read-only")
        self._say(f"{'loaded' if loaded else 'compiled'} the native pieces in "
                  f"{time.perf_counter() - t0:.1f} s")

    def native_piece(self, name):
        """Piece ``name`` (of :data:`NATIVE_PIECES`) as a Python callable over ctypes.

        The native machine code when the pieces went straight to LLVM; otherwise
        the generated Python text, run by the interpreter. For tests and the book.
        """
        if name not in NATIVE_PIECES:
            raise ValueError(f"name must be one of {NATIVE_PIECES}, not {name!r}")
        text = self.module_path.read_text()
        if not self.native:
            i = text.index(f"def {name}(")
            namespace = {"math": math, "np": np}
            exec(codegen_math_imports(text[i:]) + text[i:text.index("\n\n\n", i)],  # noqa: S102
                 namespace)
            return namespace[name]
        _module, signatures = native_module_ir(text, self._key)
        args, returns_bool, _written = signatures[name]
        return _native.python_callable(native_symbol(self._key, name),
                                      _arg_kinds(args, piece_shapes(_sizes(ast.parse(text)))),
                                      returns_bool)

    def _start_second_process(self):
        """The second compiling process (:func:`_second_process`), or None when this one
        compiles everything: a cache that is not writable, one core, or the second
        process's entry points already compiled or cached. Started before the native
        pieces are loaded, so that its Python and numba start meanwhile (it loads the
        native machine code once this process has written it, or builds its own)."""
        mod = self._mod
        second_process_wait(0.0)     # a bad SCOOTER_SECOND_PROCESS_WAIT: said before the work
        folder = self.module_path.parent / "__pycache__"
        if not (self._cache_mode == "writable" and _parallel_compile()) or any(
                getattr(mod, name).signatures
                or any(folder.glob(f"{self.module_path.stem}.{name}-*.nbi"))
                for name in SECOND_ENTRIES):
            return None
        helper = _second_process(self.module_path, self._key, ",".join(SECOND_ENTRIES))
        self._helper_started = time.perf_counter()
        if helper is not None:
            self._say(f"compiling {_SECOND_NAMES} in a second process meanwhile")
        return helper

    def _compile_entry_points(self, helper=None):
        """Compile (or load from numba's cache) each entry point, with progress messages.

        With a writable cache and two or more cores, a second process compiles the
        integrator ``dopri5`` and ``evaluate`` (:data:`SECOND_ENTRIES`) at the same
        time (:func:`_second_process`), while this one compiles the C-callable
        right-hand side ``rhs_c`` (the model's call tree, which ``dopri5`` calls by
        address) and the rest; this one then loads them from the cache. If that
        process (``helper``, started by :meth:`_start_second_process`) fails, this one
        compiles them.
        """
        mod = self._mod
        t_all = time.perf_counter()
        loaded = 0
        try:
            calls = entry_calls(mod)
            for i, (name, call) in enumerate(calls.items(), 1):
                if helper is not None and name in SECOND_ENTRIES:
                    helper = self._wait_for(helper, i, len(calls))
                loaded += self._compile_one(mod, name, call, i, len(calls))
        finally:    # Ctrl-C, SIGTERM or an error: the second process is stopped too
            if helper is not None:
                stop_second_process(helper)
        for name in calls:  # from now on a call with other types raises TypeError
            getattr(mod, name).disable_compile()
        if self._cache_mode == "writable":  # all compiled or loaded: bless what is on disk
            write_manifest(self.module_path)
        if loaded:
            self._say(f"loaded {loaded} compiled functions from the cache in "
                      f"{time.perf_counter() - t_all:.1f} s")

    def _wait_for(self, helper, i, total):
        """Wait for the second process; None when it compiled its entry points."""
        t0 = time.perf_counter()
        wait = min(_SECOND_PROCESS_TIMEOUT, second_process_wait(t0 - self._helper_started))
        self._say(f"[{i}/{total}] waiting for the second process ({_SECOND_NAMES}, at most "
                  f"{wait:.0f} s) ...")
        try:
            code = helper.wait(timeout=wait)
        except subprocess.TimeoutExpired:            # hung, or stopped (SIGSTOP)
            stop_second_process(helper)
            code = f"no answer in {wait:.0f} s"
        if code != 0:
            self._say(f"[{i}/{total}] the second process failed ({code}): compiling "
                      f"{_SECOND_NAMES} here")
        else:
            self._say(f"[{i}/{total}] the second process compiled {_SECOND_NAMES} "
                      f"(waited {time.perf_counter() - t0:.1f} s)")
        return None

    def _compile_one(self, mod, name, call, i, total):
        """Compile or load one entry point; 1 if it came from the cache."""
        dispatcher = getattr(mod, name)
        if dispatcher.signatures:
            return 0
        t0 = time.perf_counter()
        cached = any((self.module_path.parent / "__pycache__").glob(
            f"{self.module_path.stem}.{name}-*.nbi"))
        if not cached:
            hint = " (the model's call tree: the longest step)" if name == "rhs_c" else ""
            self._say(f"[{i}/{total}] compiling {name}{hint} ...")
        call = _at_level(call, mod.KERNEL_OPT)
        try:
            call()
        except OSError as exc:
            if exc.errno not in _SAVE_ERRNOS:
                raise
            self._stop_saving(mod, exc)       # the cache filled up or went read-only
            if not dispatcher.signatures:
                call()
        except Exception as exc:  # an unreadable numba cache: drop it and compile anew
            if dispatcher.signatures:
                raise
            print(f"scooter: numba cache of {name} is unreadable ({type(exc).__name__}); "
                  "recompiling it", file=sys.stderr)
            drop_compiled(self.module_path, name)
            try:
                call()
            except Exception:  # a function it calls is unreadable too: drop them all
                shutil.rmtree(self.module_path.parent / "__pycache__", ignore_errors=True)
                call()
        if dispatcher.stats.cache_hits:
            return 1
        self._say(f"[{i}/{total}] compiled {name} in {time.perf_counter() - t0:.1f} s")
        if cached:
            self._say("  (its cached machine code was stale or for another processor)")
        return 0

    def _stop_saving(self, mod, exc):
        """A write into the cache failed (full, read-only): compile on without saving (one line)."""
        root = self.module_path.parent.parent
        cache._warn_once((str(root), "unusable"), f"cannot write to the cache folder {root} "
                         f"({exc.strerror or type(exc).__name__}): the run goes on, nothing "
                         "more is cached")
        _no_saving(mod)
        self._cache_mode = "unsaved"          # no manifest: what was written is not blessed

    def _ws(self):
        """This thread's workspace (made on its first use): threads never share scratch."""
        try:
            return self._tls.ws
        except AttributeError:
            ws = self._tls.ws = _Workspace(self._mod, self.n, len(self.model.body_names),
                                           len(self._point_names))
            return ws

    def _run(self, t, q, qd, p, u, level, alpha=50.0, beta=50.0):
        ws = self._ws()
        y = np.concatenate((_f(q), _f(qd)))
        p, u = _f(p), _f(u)
        status = self._mod.evaluate(float(t), y, p, u, float(alpha), float(beta),
                                    ws.buf, level, ws.dy)
        if status == 3:
            self._wrong_length(y, p, u)
        return ws, status

    def _wrong_length(self, y, p, u):
        """Raise the ValueError that names the argument of the wrong length."""
        for name, value, size in (("the state y", y, self._n2),
                                  ("the parameter vector p", p, len(self.model.parameters)),
                                  ("the input vector u", u, len(self.model.inputs))):
            if np.size(value) != size:
                raise ValueError(f"{name} must have {size} entries, got {np.size(value)}")
        raise ValueError("an argument has the wrong length")

    # -- hooks -------------------------------------------------------------------------------
    def mass_matrix_and_forces(self, t, q, qd, p, u):
        ws, _ = self._run(t, q, qd, p, u, 1)
        return ws.Mq.copy(), ws.fq.copy()

    def constraint_terms(self, t, q, qd, p, u):
        ws, _ = self._run(t, q, qd, p, u, 0)
        return ws.C.copy(), ws.D.copy(), ws.E.copy(), ws.Ddot_qd.copy(), ws.Edot.copy()

    def _outputs(self, q, p):
        ws = self._ws()
        self._mod.outputs(_f(q), _f(p), ws.pos, ws.rot, ws.pts, ws.pot)
        return ws

    def body_positions(self, q, p):
        return self._outputs(q, p).pos.copy()

    def body_rotations(self, q, p):
        return self._outputs(q, p).rot.copy()

    def points(self, q, p):
        return dict(zip(self._point_names, self._outputs(q, p).pts.copy()))

    def potential_energy(self, q, p):
        return float(self._outputs(q, p).pot[0])

    # -- faster shared methods (same numbers as the base class) ------------------------------
    def accelerations(self, t, q, qd, p, u, alpha=50.0, beta=50.0):
        ws, status = self._run(t, q, qd, p, u, 2, alpha, beta)
        if status == 1:
            raise np.linalg.LinAlgError("Singular matrix")
        n = self.n
        return ws.x[:n].copy(), ws.x[n:].copy()

    def rhs(self, t, y, p, u, alpha=50.0, beta=50.0):
        # the hot path of every integrator outside the compiled run: each line is timed
        # (make bench, "one RHS"); the lengths are checked inside evaluate (status 3)
        try:
            buf = self._tls.buf
        except AttributeError:
            buf = self._tls.buf = self._ws().buf
        dy = np.empty(self._n2)
        try:  # the fast path: float64 arrays and floats, as compiled
            status = self._evaluate(t, y, p, u, alpha, beta, buf, 2, dy)
        except TypeError:  # anything else is converted (numba does not compile anew)
            y, p, u = _f(y), _f(p), _f(u)
            status = self._mod.evaluate(float(t), y, p, u, float(alpha), float(beta), buf, 2,
                                        dy)
        if status:
            if status == 1:
                raise np.linalg.LinAlgError("Singular matrix")
            if status == 3:
                self._wrong_length(y, p, u)
        return dy

    def residuals(self, t, q, qd, p, u):
        ws, _ = self._run(t, q, qd, p, u, 0)
        return np.concatenate([ws.C, ws.D[self.mh:] @ _f(qd)])

    def kinetic_energy(self, t, q, qd, p, u):
        ws, _ = self._run(t, q, qd, p, u, 1)
        qd = _f(qd)
        return 0.5 * float(qd @ ws.Mq @ qd)

    def sample(self, t, q, qd, p, u, alpha=50.0, beta=50.0):
        """Everything a result stores about one state: one solve and one output evaluation.

        Returns a dict with ``lam`` (m, NaN for a singular matrix), ``residual``
        (m), ``energy`` (J), ``positions`` (k, 3), ``rotations`` (k, 3, 3) and
        ``points`` (dict name -> (3,)).
        """
        n = self.n
        qd = _f(qd)
        ws, status = self._run(t, q, qd, p, u, 2, alpha, beta)
        lam = np.full(self.m, np.nan) if status == 1 else ws.x[n:].copy()
        residual = np.concatenate([ws.C, ws.D[self.mh:] @ qd])
        kinetic = 0.5 * float(qd @ ws.Mq @ qd)
        self._outputs(q, p)
        return {"lam": lam, "residual": residual, "energy": kinetic + float(ws.pot[0]),
                "positions": ws.pos.copy(), "rotations": ws.rot.copy(),
                "points": dict(zip(self._point_names, ws.pts.copy()))}

    # -- the compiled integrator -------------------------------------------------------------
    @staticmethod
    def integrate(be, sc, p, y0, t_grid, *, alpha, beta, rtol, atol, method, say,
                  max_steps=None, min_step=None, falls=None, max_roll=None,
                  liftoff_tolerance=None, max_steer=None):
        """Dormand-Prince 5(4) in machine code; the contract of
        :func:`scooter.backends.integration.integrate_scipy`.

        Only ``method="RK45"`` is compiled; other methods, and inputs without a
        compiled form (``sc.compiled_inputs(model)`` None), are handed to the
        scipy stepping loop. ``falls`` (:class:`~scooter.backends.integration.FallCriteria`)
        defaults to the model's, with ``max_roll``, ``liftoff_tolerance`` and
        ``max_steer`` (the steer stop, in the kernel's ``fall`` array). The run
        is done in ten chunks so that progress can be reported between them (the
        chunks do not change the steps). Each call has a scratch buffer of its
        own, so threads may share ``be``.
        """
        from .integration import (DEFAULT_MAX_STEPS, DEFAULT_MIN_STEP, FallCriteria,
                                   guard_reason, integrate_scipy)
        max_steps = DEFAULT_MAX_STEPS if max_steps is None else max_steps
        min_step = DEFAULT_MIN_STEP if min_step is None else min_step
        if falls is None:
            falls = FallCriteria.for_model(be.model, max_roll, liftoff_tolerance, max_steer)
        spec = be.scenario_spec(sc) if method == "RK45" else None
        if spec is None:
            return integrate_scipy(be, sc, p, y0, t_grid, alpha=alpha, beta=beta, rtol=rtol,
                                   atol=atol, falls=falls, method=method, say=say,
                                   max_steps=max_steps, min_step=min_step)
        wall0 = time.perf_counter()
        mod = be._mod
        n, m = be.n, be.m
        p = _f(p)
        reasons = falls.reasons()
        failures = {2: "Singular matrix", 3: "the accelerations became non-finite",
                    4: "Required step size is less than spacing between numbers."}
        t_grid = _f(t_grid)
        t_end = float(t_grid[-1])
        tol = float(falls.liftoff_tolerance)
        max_roll = float(falls.max_roll)
        fall = falls.kernel_array()
        y = _f(y0).copy()
        f = np.zeros(2 * n)
        lam = np.zeros(m)
        out_t = np.zeros(len(t_grid) + 1)
        out_y = np.zeros((len(t_grid) + 1, 2 * n))
        out_y[0] = y
        fstate = np.array([0.0, 0.0, 0.0, float(max_steps), float(min_step)])
        # t, h_abs, t_fall, max_steps, h_min
        istate = np.array([1, 1, 0, 0, -1], dtype=np.int64)   # k_next, n_out, steps, rhs, event
        g_prev = np.ones(len(reasons))                      # roll, two normal forces, steer
        RK = rk45_tables()
        args = (y, f, lam, fstate, istate, p, spec, float(alpha), float(beta), float(rtol),
                float(atol), max_roll, tol, fall, t_grid, out_t, out_y, g_prev, *RK,
                np.zeros(mod.buffer_size()), be._rhs_address)

        def finish(fell_at, reason):
            k = int(istate[1])
            return (out_t[:k].copy(), out_y[:k].copy(), fell_at, reason, int(istate[2]),
                    int(istate[3]))

        code = mod.dopri5(0, 0.0, t_end, *args)
        if code != 0:
            return finish(0.0, f"the integrator failed: {failures[code]}")
        g_prev[:] = falls.events(y, lam)
        if np.any(g_prev <= 0):
            return finish(0.0, reasons[int(np.argmax(g_prev <= 0))] + " at the start")
        for chunk in range(1, 11):
            t_stop = t_end if chunk == 10 else t_end * chunk / 10
            code = mod.dopri5(1, t_stop, t_end, *args)
            if code == 1:
                return finish(float(fstate[2]), reasons[int(istate[4])])
            if code in (5, 6):  # stopped by a guard: the last accepted state ends the output
                k = int(istate[1])
                if out_t[k - 1] < fstate[0]:
                    out_t[k], out_y[k] = fstate[0], y
                    istate[1] += 1
                reason = guard_reason("steps" if code == 5 else "step size", float(fstate[2]),
                                      int(istate[2]), method, max_steps, min_step)
                return finish(float(fstate[2]), reason)
            if code > 1:
                return finish(float(fstate[2]), f"the integrator failed: {failures[code]}")
            say(f"[simulate {sc.name}] t = {fstate[0]:6.2f} s of {t_end:g} s "
                f"({100 * fstate[0] / t_end:3.0f} %), {time.perf_counter() - wall0:.2f} s wall "
                "(compiled)")
            if fstate[0] >= t_end:
                break
        return finish(None, None)

    def scenario_spec(self, sc):
        """The kernel's input spec of ``sc`` (``sc.compiled_inputs(model)``), or None.

        ``[K, i_tau, i_f, A, w]`` for the kernel ``scenario_inputs``, followed by a
        controller's compiled block (kernel ``controlled_inputs``); None when the
        inputs have no compiled form (the scipy loop runs them instead).
        """
        make = getattr(sc, "compiled_inputs", None)
        return None if make is None else make(self.model)


def _at_level(call, level):
    """``call`` made to compile at LLVM level ``level`` (:func:`optimisation_level`)."""
    def at_level():
        with optimisation_level(level):
            return call()
    return at_level


def _f(x):
    return np.ascontiguousarray(x, dtype=float)


def _say_factory(enabled, start):
    def say(msg):
        if enabled:
            print(f"[numba {time.perf_counter() - start:5.1f} s] {msg}", file=sys.stderr,
                  flush=True)
    return say
