"""The parent side of the grading sandbox: student code runs in a child process, never here.

Design (see exercises/README.md, "How grading is isolated"):

- The grading process (pytest with the graders) never imports a submission. Each exercise's
  file is copied into a fresh scratch folder and imported by a fresh interpreter
  (``python -I``: no PYTHONPATH, no user site, no current folder on the path), started by
  :class:`Child` with a minimal environment, in its own session, and with resource limits set
  before it runs anything: address space (``EXERCISES_MEMORY_MB``, default 2048), CPU time, file
  size (16 MB: its stdout and stderr go to files), no core dumps, and, when grading as root and
  the interpreter is readable by others (Gradescope), the unprivileged user ``nobody`` with no
  right to create processes or threads.
- A grader's ``ex.f(x)`` sends ``f`` and its arguments as plain data (JSON, arrays as raw bytes of
  float64/int64/complex128/bool) and gets back plain data, decoded strictly here with size
  limits. A function the grader passes as an argument stays here; the child calls it back by
  number. The grader then checks that data: a submission can compute whatever it likes, but it
  cannot reach the checks, pytest, the score or the results file.
- Time is enforced from outside: each call waits at most until the test's deadline, and then the
  child's whole process group (and any descendant left behind, found because this process is a
  child subreaper) is killed with SIGKILL. A dead or killed child is started again for the next
  test; an exercise whose import fails, crashes or hangs fails at once in its later tests.
"""
import base64
import builtins
import ctypes
import json
import os
import resource
import select
import shutil
import signal
import stat
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CHILD_SOURCE = (HERE / "_child.py").read_text()  # read once, before any submission runs
MAX_MESSAGE = 8 * 2**20          # bytes of one reply
MAX_ELEMENTS = 2_000_000         # entries of all arrays in one reply
MAX_TEXT = 2000                  # characters of a message kept for feedback
IMPORT_TIMEOUT = float(os.environ.get("EXERCISES_IMPORT_TIMEOUT", 20.0))
MEMORY_MB = int(os.environ.get("EXERCISES_MEMORY_MB", 2048))
FILE_LIMIT = 16 * 2**20
NOBODY = 65534


class RemoteError(Exception):
    """An exception raised by the submission's code in the child (type name kept as text)."""

    def __init__(self, types, message, where=""):
        super().__init__(message)
        self.remote_type = types[0] if types else "Exception"
        self.where = where


class ChildDied(AssertionError):
    """The child process ended, sent garbage or was killed."""


class ChildTimeout(ChildDied):
    """The child did not answer before the deadline and was killed."""

    def __init__(self, message, limit):
        super().__init__(message)
        self.limit = limit


# builtin exceptions a grader may catch by type: a remote one of these types is re-raised as a
# subclass of both RemoteError and the builtin (never SystemExit, KeyboardInterrupt or pytest's)
_CATCHABLE = ["NotImplementedError", "RuntimeError", "ValueError", "TypeError", "IndexError",
              "KeyError", "ZeroDivisionError", "ArithmeticError", "LinAlgError",
              "AttributeError", "NameError"]
_CLASSES = {}


def remote_exception(info):
    types = [str(t) for t in info.get("types", [])][:12] or ["Exception"]
    message = str(info.get("message", ""))[:MAX_TEXT]
    where = str(info.get("where", ""))[:400]
    base = next((t for t in types if t in _CATCHABLE), None)
    if base is None:
        return RemoteError(types, message, where)
    if base not in _CLASSES:
        builtin = np.linalg.LinAlgError if base == "LinAlgError" else getattr(builtins, base)
        _CLASSES[base] = type(f"Remote{base}", (RemoteError, builtin), {})
    return _CLASSES[base](types, message, where)


class Opaque:
    """A value the child could not send as plain data (an object, a function, ...)."""

    def __init__(self, kind, text):
        self.kind, self.text = kind, text

    def __repr__(self):
        return f"<{self.kind}: {self.text}>"


# --- strict decoding of what the child sends ---------------------------------------------------

_DTYPES = {"<f8": np.float64, "<i8": np.int64, "<c16": np.complex128, "|b1": np.bool_}


def encode(value, callbacks, depth=0):
    """Arguments for the child; callables are kept here and sent as numbers."""
    if depth > 20:
        raise ValueError("arguments nested too deeply")
    if value is None or isinstance(value, (bool, str, int, float)):
        return value
    if isinstance(value, complex):
        return {"__c__": [value.real, value.imag]}
    if isinstance(value, np.generic):
        return encode(value.item(), callbacks, depth + 1)
    if isinstance(value, np.ndarray):
        arr = np.ascontiguousarray(value.astype(np.complex128 if value.dtype.kind == "c" else
                                                np.float64 if value.dtype.kind == "f" else value.dtype))
        return {"__nd__": arr.dtype.str, "shape": list(arr.shape),
                "b64": base64.b64encode(arr.tobytes()).decode()}
    if isinstance(value, tuple):
        return {"__t__": [encode(v, callbacks, depth + 1) for v in value]}
    if isinstance(value, list):
        return [encode(v, callbacks, depth + 1) for v in value]
    if isinstance(value, dict):
        return {"__d__": [[str(k), encode(v, callbacks, depth + 1)] for k, v in value.items()]}
    if callable(value):
        callbacks.append(value)
        return {"__cb__": len(callbacks) - 1}
    raise TypeError(f"cannot send {type(value).__name__} to the child")


def decode(value, budget=None, depth=0):
    """Plain data from the child, checked: only the forms :func:`encode` of _child.py writes."""
    budget = budget if budget is not None else [MAX_ELEMENTS]
    if depth > 22:
        raise ValueError("data nested too deeply")
    if value is None or isinstance(value, (bool, int, float)):
        return value
    if isinstance(value, str):
        return value[:MAX_TEXT]
    if isinstance(value, list):
        budget[0] -= len(value)
        if budget[0] < 0:
            raise ValueError("too much data")
        return [decode(v, budget, depth + 1) for v in value]
    if isinstance(value, dict):
        if set(value) == {"__t__"} and isinstance(value["__t__"], list):
            return tuple(decode(value["__t__"], budget, depth + 1))
        if set(value) == {"__c__"}:
            re_, im = value["__c__"]
            return complex(float(re_), float(im))
        if set(value) == {"__nd__", "shape", "b64"}:
            dtype = _DTYPES[value["__nd__"]]
            shape = tuple(int(n) for n in value["shape"])
            if len(shape) > 8 or any(n < 0 for n in shape):
                raise ValueError("bad array shape")
            size = int(np.prod(shape, dtype=np.int64))
            budget[0] -= size
            if budget[0] < 0:
                raise ValueError("array too large")
            raw = base64.b64decode(value["b64"], validate=True)
            if len(raw) != size * np.dtype(dtype).itemsize:
                raise ValueError("array data does not match its shape")
            return np.frombuffer(raw, dtype=dtype).reshape(shape).copy()
        if set(value) == {"__d__"}:
            return {str(k)[:200]: decode(v, budget, depth + 1) for k, v in value["__d__"]}
        if "__x__" in value and set(value) <= {"__x__", "repr"}:
            return Opaque(str(value["__x__"])[:100], str(value.get("repr", ""))[:200])
    raise ValueError(f"unexpected data of type {type(value).__name__}")


# --- process control -----------------------------------------------------------------------------

_SUBREAPER = False


def _become_subreaper():
    """Orphaned descendants of the children are re-parented here, so they can be found and killed."""
    global _SUBREAPER
    if _SUBREAPER or not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(36, 1, 0, 0, 0)  # PR_SET_CHILD_SUBREAPER
    except (OSError, AttributeError):
        pass
    _SUBREAPER = True


def _orphans(known):
    """Pids of processes whose parent is this process, except ``known`` ones."""
    me, found = os.getpid(), []
    try:
        entries = os.listdir("/proc")
    except OSError:
        return found
    for entry in entries:
        if not entry.isdigit() or int(entry) in known:
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                fields = fh.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == me:
            found.append(int(entry))
    return found


def _others_can_run(path):
    """True if the user ``nobody`` can traverse to and execute ``path``."""
    path = Path(path).resolve()
    for parent in [*reversed(path.parents)]:
        if not os.stat(parent).st_mode & stat.S_IXOTH:
            return False
    return bool(os.stat(path).st_mode & stat.S_IXOTH)


def drop_privileges():
    """Run the children as ``nobody`` when grading as root and the interpreter allows it."""
    if os.environ.get("EXERCISES_CHILD_USER", "auto") == "same":
        return False
    if not hasattr(os, "getuid") or os.getuid() != 0:
        return False
    try:
        return _others_can_run(sys.executable) and _others_can_run(Path(np.__file__).parent)
    except OSError:
        return False


class Child:
    """One exercise file, imported in a fresh sandboxed interpreter; call its functions by name."""

    def __init__(self, source_file, name):
        self.source_file = Path(source_file)
        self.name = name
        self.proc = None
        self.functions, self.constants = [], {}
        self.scratch = None

    # start and stop
    def start(self, deadline):
        _become_subreaper()
        self.scratch = Path(tempfile.mkdtemp(prefix=f"grade-{self.name}-"))
        suffix = ".ipynb" if self.source_file.suffix == ".ipynb" else ".py"
        local = self.scratch / f"{self.name}{suffix}"
        shutil.copyfile(self.source_file, local)
        self.before = set(_orphans(set()))
        as_nobody = drop_privileges()
        if as_nobody:
            for p in (self.scratch, local):
                os.chown(p, NOBODY, NOBODY)
        parent_in, child_out = os.pipe()
        child_in, parent_out = os.pipe()
        env = {"PATH": "/usr/bin:/bin", "HOME": str(self.scratch), "LANG": "C.UTF-8",
               "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
               "NUMBA_NUM_THREADS": "1", "MPLBACKEND": "Agg", "PYTHONDONTWRITEBYTECODE": "1",
               "PYTHONHASHSEED": "0"}
        cpu = int(max(5, deadline - time.monotonic()) + 60)

        def limits():  # runs in the child between fork and exec
            resource.setrlimit(resource.RLIMIT_AS, (MEMORY_MB * 2**20,) * 2)
            resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_LIMIT,) * 2)
            resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
            resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 5))
            if as_nobody:
                os.setgroups([])
                os.setgid(NOBODY)
                os.setuid(NOBODY)
                resource.setrlimit(resource.RLIMIT_NPROC, (0, 0))

        with open(self.scratch / "output.txt", "wb") as out:
            self.proc = subprocess.Popen(
                [sys.executable, "-I", "-c", CHILD_SOURCE, str(child_in), str(child_out)],
                cwd=self.scratch, env=env, stdin=subprocess.DEVNULL, stdout=out, stderr=out,
                pass_fds=(child_in, child_out), start_new_session=True, preexec_fn=limits,
                close_fds=True)
        os.close(child_in)
        os.close(child_out)
        self.rfd, self.wfd = parent_in, parent_out
        self._send({"op": "import", "path": local.name, "name": self.name}, deadline)
        reply = self._receive(deadline, "importing")
        if isinstance(reply, dict) and "error" in reply:  # the submission failed while importing
            error = reply["error"]
            raise remote_exception(error if isinstance(error, dict) else {})
        try:
            if not isinstance(reply, dict):
                raise ValueError("not an object")
            self.functions = [str(f) for f in reply.get("functions", [])][:1000]
            constants = decode(reply.get("constants", {"__d__": []}))
            self.constants = constants if isinstance(constants, dict) else {}
        except (ValueError, TypeError, KeyError, AttributeError, RecursionError) as exc:
            raise ChildDied(f"the process running your code sent a malformed reply while importing "
                            f"({exc})") from None

    def alive(self):
        return self.proc is not None and self.proc.poll() is None

    def stop(self):
        """Kill the child's process group and anything it left behind; remove its scratch folder."""
        if self.proc is not None:
            for fd in (self.rfd, self.wfd):
                try:
                    os.close(fd)
                except OSError:
                    pass
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
            self.proc = None
        for _ in range(20):  # descendants that escaped the group (setsid, double fork)
            orphans = _orphans(getattr(self, "before", set()))
            if not orphans:
                break
            for pid in orphans:
                try:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                except (ProcessLookupError, ChildProcessError, PermissionError):
                    pass
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)
            self.scratch = None

    def output(self, limit=600):
        """The first characters the child printed (its stdout and stderr), for feedback."""
        try:
            with open(self.scratch / "output.txt", "rb") as fh:
                return fh.read(limit).decode(errors="replace")
        except (OSError, TypeError):
            return ""

    # messages
    def _send(self, message, deadline):
        data = json.dumps(message).encode()
        data = struct.pack(">I", len(data)) + data
        view = memoryview(data)
        while view:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise ChildTimeout("sending", 0)
            _, writable, _ = select.select([], [self.wfd], [], remaining)
            if not writable:
                continue
            try:
                n = os.write(self.wfd, view[:65536])
            except (BrokenPipeError, OSError):
                raise self._died("receiving its arguments") from None
            view = view[n:]

    def _read(self, n, deadline, doing):
        data = bytearray()
        while len(data) < n:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise ChildTimeout(doing, 0)
            readable, _, _ = select.select([self.rfd], [], [], remaining)
            if not readable:
                continue
            chunk = os.read(self.rfd, min(n - len(data), 2**20))
            if not chunk:
                raise self._died(doing)
            data += chunk
        return bytes(data)

    def _receive(self, deadline, doing):
        (n,) = struct.unpack(">I", self._read(4, deadline, doing))
        if n > MAX_MESSAGE:
            raise ChildDied(f"your code sent {n} bytes while {doing}: more than the limit of "
                            f"{MAX_MESSAGE // 2**20} MB (return arrays, not huge objects)")
        raw = self._read(n, deadline, doing)
        try:
            return json.loads(raw)
        except (ValueError, RecursionError):
            raise ChildDied(f"the process running your code sent data that is not a reply while "
                            f"{doing} (did it write to a file descriptor it does not own?)") from None

    def _died(self, doing):
        try:
            self.proc.wait(timeout=2)
        except subprocess.TimeoutExpired:
            pass
        code = self.proc.poll()
        if code is not None and code < 0:
            how = f"was killed by signal {signal.Signals(-code).name}"
            if -code == signal.SIGXFSZ:
                how += " (it wrote more than the 16 MB output limit)"
            elif -code == signal.SIGXCPU:
                how += " (CPU time limit)"
        else:
            how = f"ended with exit status {code}"
        printed = self.output().strip()
        extra = f"; it printed: {printed[:300]!r}" if printed else ""
        if code is not None and code > 0 and "MemoryError" in printed:
            how += f" (out of memory: the limit is {MEMORY_MB} MB)"
        return ChildDied(f"the process running your code {how} while {doing} "
                         f"(sys.exit, os._exit, a crash or a memory limit){extra}")

    def call(self, name, args, kwargs, deadline, limit):
        callbacks = []
        self._send({"op": "call", "name": name, "args": encode(list(args), callbacks),
                    "kwargs": encode(dict(kwargs), callbacks)}, deadline)
        doing = f"running {name}()"
        while True:
            try:
                reply = self._receive(deadline, doing)
            except ChildTimeout:
                raise ChildTimeout(doing, limit) from None
            if not isinstance(reply, dict):
                raise ChildDied(f"malformed reply while {doing}")
            if reply.get("op") == "callback":
                self._answer_callback(reply, callbacks, deadline)
                continue
            if "error" in reply:
                raise remote_exception(reply["error"] if isinstance(reply["error"], dict) else {})
            if "result" not in reply:
                raise ChildDied(f"malformed reply while {doing}")
            try:
                return decode(reply["result"])
            except (ValueError, TypeError, KeyError, RecursionError) as exc:
                raise ChildDied(f"{name}() returned data the grader cannot read: {exc}") from None

    def _answer_callback(self, request, callbacks, deadline):
        try:
            function = callbacks[int(request["id"])]
            args = decode(request.get("args", []))
            kwargs = decode(request.get("kwargs", {"__d__": []}))
            if not isinstance(args, list) or not isinstance(kwargs, dict):
                raise TypeError("bad arguments")
            reply = {"result": encode(function(*args, **kwargs), [])}
        except Exception as exc:  # the grader's function failed on the student's arguments
            reply = {"error": f"{type(exc).__name__}: {exc}"[:MAX_TEXT]}
        self._send(reply, deadline)
