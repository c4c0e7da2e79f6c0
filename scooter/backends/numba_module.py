"""The generated module of the fast backend: its text, key, checksum and file (book section 10.3).

One module file per model in the cache folder (:func:`scooter.toolkit.cache.cache_dir`):
the generated pieces of :mod:`scooter.backends.codegen` (or, with
:func:`native_requested`, numba wrappers that call their native code,
:mod:`scooter.backends.native`), followed by the kernels of
:mod:`scooter.backends.numba_kernels`, keyed by the model's content, the
generator, the kernels' text and the numba version, and ending with the
SHA-256 of its text: a file whose checksum does not match is regenerated.
"""
from __future__ import annotations

import ast
import contextlib
import errno
import hashlib
import inspect
import os
import shutil
import sys
from pathlib import Path

import numpy as np

from ..toolkit import cache
from . import native as _native
from .codegen import GENERATOR_VERSION, pieces_source
from .numba_kernels import KERNELS, RHS_C_ARGS

__all__ = ["MODULE_PREFIX", "NATIVE_PIECES", "native_requested", "KERNEL_OPT", "kernel_opt",
           "optimisation_level", "module_key",
           "generated_module_path", "piece_shapes", "native_symbol", "native_binary_path",
           "native_module_ir", "module_text", "ensure_module_file", "temporary_module"]

# ----------------------------------------------------------------------------------------
# Writing and checking the generated module.
# ----------------------------------------------------------------------------------------
_DECORATORS = {
    "entry": '@njit(cache=True, error_model="numpy")',
    "helper": '@njit(cache=True, error_model="numpy", no_cpython_wrapper=True)',
    "generated": '@njit(cache=True, error_model="numpy", no_cpython_wrapper=True)',
    "cfunc": "# compiled by the backend with numba.cfunc (C signature), see rhs_c_signature",
}
_CHECK_PREFIX = "# sha256 of the text above: "
MODULE_PREFIX = "scooter_numba_"


def _kernel_source():
    """The kernels' text, each with its decorator."""
    return "\n\n".join(_DECORATORS[role] + "\n" + inspect.getsource(k) for k, role in KERNELS)


def _numba_version():
    import numba
    return numba.__version__


def native_requested(native=None) -> bool:
    """Whether the generated pieces go straight to LLVM (:mod:`~scooter.backends.native`).

    ``native`` if given; else on, unless the environment sets ``SCOOTER_NATIVE=0``
    (then numba compiles the pieces, as it compiles the kernels).
    """
    if native is not None:
        return bool(native)
    return os.environ.get("SCOOTER_NATIVE", "1").strip().lower() not in ("0", "no", "false", "off")


#: LLVM's optimisation level for the numba kernels (numba's ``NUMBA_OPT`` scale, 0-3),
#: when the environment does not set ``NUMBA_OPT``. The hot arithmetic is in the native
#: pieces, which keep numba's own level (3); the kernels around them (assembly, solve,
#: integrator) run as fast at level 1 and compile no slower: ``make bench`` measures both
#: in one run (its ``numba-O3`` row, book chapter 10, *The kernels' optimisation level*).
KERNEL_OPT = 1


def kernel_opt(opt=None) -> int:
    """The optimisation level the kernels are compiled at: ``opt`` if given (0-3), else
    ``NUMBA_OPT`` when the environment sets it (numba's own setting governs both the
    kernels and the native pieces), else :data:`KERNEL_OPT`."""
    if opt is None:
        if not os.environ.get("NUMBA_OPT", "").strip():
            return KERNEL_OPT
        from numba.core import config
        return int(config.OPT)
    if isinstance(opt, bool) or not isinstance(opt, (int, np.integer)) or not 0 <= opt <= 3:
        raise ValueError(f"opt must be an optimisation level 0, 1, 2 or 3, not {opt!r}")
    return int(opt)


@contextlib.contextmanager
def optimisation_level(level):
    """Compile at LLVM level ``level`` inside the block (numba's ``config.OPT``, restored
    after), holding numba's compiler lock so that no other thread compiles meanwhile."""
    from numba.core import config
    from numba.core.compiler_lock import global_compiler_lock
    with global_compiler_lock:
        saved = config.OPT
        if int(saved) == level and not saved.is_opt_max:
            yield
            return
        config.OPT = config._OptLevel(level)
        try:
            yield
        finally:
            config.OPT = saved


def module_key(model, native=None, opt=None) -> str:
    """Content key of the generated module: model, generator, kernels, numba, Python, mode,
    the kernels' optimisation level (:func:`kernel_opt`) and the target processor
    (``NUMBA_CPU_NAME``: host and generic builds never mix)."""
    pieces = (("native", _native.NATIVE_VERSION, inspect.getsource(_native))
              if native_requested(native) else ("numba-pieces",))
    return cache.content_key("numba-backend", model.key, GENERATOR_VERSION, _kernel_source(),
                             _numba_version(), sys.version_info[:2], np.__version__, *pieces,
                             ("kernel-opt", kernel_opt(opt)), _native.target_tag())


def generated_module_path(model, native=None, opt=None) -> Path:
    """Where the generated module of ``model`` lives (in the cache folder)."""
    key = module_key(model, native, opt)
    return cache.cache_dir() / f"numba-{key[:24]}" / f"{MODULE_PREFIX}{key[:24]}.py"


#: The generated functions that :mod:`~scooter.backends.native` compiles straight to LLVM.
NATIVE_PIECES = ("eval_dynamics", "eval_outputs", "sparse_solve", "assemble", "right_side")
_TEXT_PREFIX = "_text_"


def piece_shapes(sizes) -> dict:
    """Shapes of the array arguments of the generated pieces, from the module's sizes."""
    N, MH, M, NB6 = sizes["N"], sizes["MH"], sizes["M"], sizes["NB6"]
    K, NPT, NP, NU = sizes["NBODIES"], sizes["NPOINTS"], sizes["NP"], sizes["NU"]
    return dict(q=(N,), qd=(N,), p=(NP,), u=(NU,), L=(NB6, N), lqd=(NB6,), Mhat=(NB6, NB6),
                Qhat=(NB6,), Qhat_v=(NB6,), C=(MH,), D=(M, N), E=(M,), Ddot_qd=(M,),
                Edot=(M,), positions=(K, 3), rotations=(K, 3, 3), points=(NPT, 3),
                potential=(1,), Mq=(N, N), b=(N + M,), r=(NB6,), f=(N,))


def _sizes(tree) -> dict:
    """The integer constants (``N = 17``) at the top level of a parsed text."""
    return {node.targets[0].id: node.value.value for node in tree.body
            if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name)
            and isinstance(node.value, ast.Constant) and type(node.value.value) is int}


def native_symbol(key, name) -> str:
    """The symbol under which the native code of piece ``name`` is published."""
    return f"scooter_{key[:24]}_{name}"


def native_binary_path(module_path) -> Path:
    """The cached machine code of the native pieces of the module at ``module_path``,
    for the target processor."""
    module_path = Path(module_path)
    return module_path.with_name(f"{module_path.stem}.native-{_native.target_tag()}.bin")


def _arg_kinds(args, shapes) -> list:
    """The argument list of :func:`~scooter.backends.native.native_function`: ``"x[]"``
    for an array argument, ``"x"`` for a float."""
    return [f"{a}[]" if a in shapes else a for a in args]


def native_module_ir(text, key):
    """LLVM IR of the ``_text_`` pieces of a generated module's text, and their signatures."""
    tree = ast.parse(text)
    lines = text.split("\n")
    chunks = []
    for node in tree.body:
        if isinstance(node, ast.FunctionDef) and node.name.startswith(_TEXT_PREFIX):
            chunk = "\n".join(lines[node.lineno - 1:node.end_lineno])
            chunks.append(chunk.replace("def " + _TEXT_PREFIX, "def ", 1))
    return _native.translate("\n\n".join(chunks), piece_shapes(_sizes(tree)),
                            native_symbol(key, ""), names=NATIVE_PIECES)


#: IR built while a module text was written, for the backend that loads it next.
_IR_MEMO: dict = {}


def _native_pieces(pieces, key):
    """``(wrappers, texts)``: numba wrappers that call the native pieces, and the pieces' text.

    Raises :class:`~scooter.backends.native.Unsupported` when a piece cannot be translated.
    """
    tree = ast.parse(pieces)
    lines = pieces.split("\n")
    shapes = piece_shapes(_sizes(tree))
    _module, signatures = _native.translate(pieces, shapes, native_symbol(key, ""),
                                           names=NATIVE_PIECES)
    _IR_MEMO[key] = _module  # used by the backend that loads this text, if it is this process
    nodes = {node.name: node for node in tree.body
             if isinstance(node, ast.FunctionDef) and node.name in NATIVE_PIECES}
    inside = {i for node in nodes.values() for i in range(node.lineno - 1, node.end_lineno)}
    keep = [line for i, line in enumerate(lines) if i not in inside]
    texts, wrappers = [], []
    for name, node in nodes.items():
        text = "\n".join(lines[node.lineno - 1:node.end_lineno])
        texts.append(text.replace(f"def {name}(", f"def {_TEXT_PREFIX}{name}(", 1))
        args, returns_bool, written = signatures[name]
        kinds = _arg_kinds(args, shapes)
        passed = [x if x not in shapes or x in written else f"np.ascontiguousarray({x})"
                  for x in args]
        doc = ast.get_docstring(node) or ""
        call = f"_native_{name}({', '.join(passed)})"
        wrappers.append(
            f"_native_{name} = native_function({native_symbol(key, name)!r}, {kinds!r}, "
            f"{returns_bool})\n\n\n"
            f"def {name}({', '.join(args)}):\n"
            f'    """{doc.splitlines()[0] if doc else name}\n\n'
            f"    Native code compiled from {_TEXT_PREFIX}{name} below (scooter.backends.native).\n"
            f'    """\n'
            f"    {'return ' if returns_bool else ''}{call}\n")
    return "\n".join(keep).rstrip() + "\n\n\n" + "\n\n".join(wrappers), texts


#: The generated pieces that numba would take far longer to compile, written out, than the
#: native translator does: with numba-compiled pieces each calls its kernel of loops
#: instead (same operations in the same order).
BY_LOOPS = {"assemble": "assemble_loops", "right_side": "right_side_loops"}


def _pieces_by_loops(pieces) -> str:
    """``pieces`` with the written-out functions of :data:`BY_LOOPS` replaced by calls of
    their kernels of loops (:mod:`~scooter.backends.numba_kernels`)."""
    lines = pieces.split("\n")
    nodes = [n for n in ast.parse(pieces).body
             if isinstance(n, ast.FunctionDef) and n.name in BY_LOOPS]
    for node in sorted(nodes, key=lambda n: -n.lineno):
        args = ", ".join(a.arg for a in node.args.args)
        loops = [f"def {node.name}({args}):",
                 f'    """By the loops of {BY_LOOPS[node.name]} (numba compiles the pieces)."""',
                 f"    {BY_LOOPS[node.name]}({args})"]
        lines[node.lineno - 1:node.end_lineno] = loops
    return "\n".join(lines)


def module_text(model, key, native=None, opt=None) -> str:
    """The full text of the generated module, ending with its checksum line.

    With :func:`native_requested`, the pieces of :data:`NATIVE_PIECES` stay in the module
    as plain functions (``_text_...``, not compiled by numba) and numba compiles small
    wrappers that call their native code instead; ``NATIVE`` in the module says which.
    """
    pieces, _digest = pieces_source(model)
    texts, is_native = [], False
    if native_requested(native):
        try:
            pieces, texts = _native_pieces(pieces, key)
            is_native = True
        except _native.Unsupported as exc:
            print(f"scooter: the generated pieces of model {model.name!r} cannot go straight to "
                  f"LLVM ({exc}); numba compiles them", file=sys.stderr)
    if not is_native:
        pieces = _pieces_by_loops(pieces)
    pieces = pieces.replace("\ndef ", "\n" + _DECORATORS["generated"] + "\ndef ")
    pieces = f"NATIVE = {is_native}\nKERNEL_OPT = {kernel_opt(opt)}\n" + pieces
    if texts:
        pieces += ("\n\n\n# The text the native pieces are compiled from (never run by numba).\n"
                   + "\n\n\n".join(texts))
    head = (f'"""Fast-backend module for model {model.name!r}, generated by scooter.backends.codegen.\n\n'
            "Do not edit: it is rebuilt when the model, the generator, the kernels of\n"
            "scooter.backends.numba_backend or the numba version change.\n"
            f'"""\nimport math\n\nimport numpy as np\nfrom numba import carray, njit\n\n'
            "from scooter.backends.native import function_at_address, native_function\n\n"
            f'KEY = "{key}"\n'
            f"call_rhs = function_at_address({RHS_C_ARGS!r})\n")
    body = head + "\n" + pieces + "\n\n" + _kernel_source()
    digest = hashlib.sha256(body.encode()).hexdigest()
    return body + _CHECK_PREFIX + digest + "\n"


def _checksum_ok(path: Path) -> bool:
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError):
        return False
    body, sep, last = text.rpartition(_CHECK_PREFIX)
    return bool(sep) and last.strip() == hashlib.sha256(body.encode()).hexdigest()


def ensure_module_file(model, path=None, key=None, say=None, native=None, opt=None) -> bool:
    """Write the generated module of ``model`` unless a valid one exists; True if written.

    A file whose checksum line does not match its text (truncated, edited,
    half-written by a crashed process) is removed with its compiled code and
    generated anew. The write is atomic.
    """
    key = key or module_key(model, native, opt)
    path = Path(path) if path is not None else generated_module_path(model, native, opt)
    say = say or (lambda msg: None)
    if path.is_dir() or path.parent.is_file():
        raise IsADirectoryError(errno.EISDIR, "an entry of the wrong kind is in the way",
                                str(path if path.is_dir() else path.parent))
    if path.exists():
        if _checksum_ok(path):
            return False
        print(f"scooter: generated module {path} is corrupt; rebuilding it", file=sys.stderr)
        shutil.rmtree(path.parent / "__pycache__", ignore_errors=True)
        path.unlink(missing_ok=True)
    say(f"generating code for model {model.name!r} (common subexpressions)")
    text = module_text(model, key, native, opt)
    # Create the file atomically and only if no other process has done so meanwhile:
    # rewriting it would change its modification time and invalidate numba's cache.
    tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
    cache.atomic_write_bytes(tmp, text.encode())
    try:
        os.link(tmp, path)
    except FileExistsError:
        pass
    except OSError:  # no hard links on this file system
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    cache.mark(path.parent.parent)
    say(f"wrote {path} ({len(text.splitlines())} lines)")
    return True


def temporary_module(model, key, native=None, opt=None) -> Path:
    """The generated module written to a fresh temporary folder, removed when Python exits."""
    import atexit
    import tempfile
    folder = Path(tempfile.mkdtemp(prefix="scooter-numba-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    path = folder / f"{MODULE_PREFIX}{key[:24]}.py"
    path.write_text(module_text(model, key, native, opt))
    return path
