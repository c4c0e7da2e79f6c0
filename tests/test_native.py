"""The generated pieces straight to LLVM (scooter.backends.native, book section 10.3).

The translator must do exactly what the Python text does: same operations in the
same order, so the machine code agrees with the interpreter to the last bit. It
must refuse what it does not know (the backend then compiles the pieces with
numba), and its cache must never load damaged machine code.
"""
import math
import re

import numba
import numpy as np
import pytest

from scooter.backends import native
from scooter.backends import compiled_cache as cc
from scooter.backends import numba_backend as nb
from scooter.backends import numba_module
from scooter.backends import parallel_compile as pc

TEXT = '''
def f(t, a, M, R, out):
    """A piece: every construct the generator writes."""
    x0 = a[0]*a[1] - a[2]/a[3] + t
    x1 = x0**2 + x0**3 - a[1]**(-2) + a[2]**0.5 + (1/2)*a[0]
    x2 = math.sin(x1) + math.cos(x0) - math.sqrt(abs(a[3])) + math.atan2(a[0], a[1])
    x3 = -x2 + max(x0, x1) + min(x1, x2) + a[0]**2.5
    out[0] = x3
    out[1] = M[1, 2]*R[1, 2, 0] - x1
    out[2] = math.tan(a[0]) + math.exp(-a[1]) + math.log(a[2])


def g(A, b):
    """Early returns, as in the sparse solve."""
    m = abs(A[0, 0])
    m = max(m, abs(A[1, 0]))
    if A[0, 0] == 0.0 or abs(A[0, 0]) < 0.1 * m:
        return False
    inv = 1.0 / A[0, 0]
    lik = A[1, 0] * inv
    b1 = b[1] - lik * b[0]
    b[1] = b1
    if b1 != b1:
        return False
    return True
'''
SHAPES = {"a": (4,), "M": (2, 3), "R": (2, 3, 2), "out": (3,), "A": (2, 2), "b": (2,)}


def _python(name):
    namespace = {"math": math}
    exec(TEXT, namespace)  # noqa: S102 - our own text
    return namespace[name]


@pytest.fixture(scope="module")
def compiled():
    module, signatures = native.translate(TEXT, SHAPES, "scooter_test_native_")
    library = native._compile(module, "scooter_test_native")
    native.publish(library, ["scooter_test_native_f", "scooter_test_native_g"])
    kinds = {n: [f"{a}[]" if a in SHAPES else a for a in sig[0]] for n, sig in signatures.items()}
    return {n: native.python_callable("scooter_test_native_" + n, kinds[n], signatures[n][1])
            for n in signatures}, signatures, library


def test_signatures_say_what_is_written(compiled):
    _calls, signatures, _lib = compiled
    assert signatures["f"] == (["t", "a", "M", "R", "out"], False, ["out"])
    assert signatures["g"] == (["A", "b"], True, ["b"])


def test_machine_code_agrees_with_the_text_to_the_last_bit(compiled):
    """Arithmetic in the text's order is bit for bit; integer powers are products (Python
    calls pow), so they may differ in the last bit: 4 ulp at most here."""
    calls, _s, _lib = compiled
    rng = np.random.default_rng(4)
    f = _python("f")
    for _ in range(50):
        a = rng.uniform(0.2, 3.0, 4)
        M, R = rng.normal(size=(2, 3)), rng.normal(size=(2, 3, 2))
        t = float(rng.normal())
        ref, out = np.zeros(3), np.zeros(3)
        f(t, a, M, R, ref)
        calls["f"](t, a, M, R, out)
        ulps = np.abs(out - ref) / np.spacing(np.abs(ref))
        assert ulps.max() <= 4, ulps


def test_early_returns_and_nan_checks(compiled):
    calls, _s, _lib = compiled
    g = _python("g")
    for A, b in [(np.array([[2.0, 0.0], [1.0, 1.0]]), np.array([1.0, 4.0])),   # accepted
                 (np.array([[0.0, 0.0], [1.0, 1.0]]), np.array([1.0, 4.0])),   # zero pivot
                 (np.array([[0.01, 0.0], [1.0, 1.0]]), np.array([1.0, 4.0])),  # small pivot
                 (np.array([[1.0, 0.0], [1.0, 1.0]]), np.array([np.inf, np.inf]))]:  # NaN
        b_ref, b_nat = b.copy(), b.copy()
        with np.errstate(invalid="ignore"):
            expected = g(A, b_ref)
        assert calls["g"](A, b_nat) == expected
        assert np.array_equal(b_nat, b_ref, equal_nan=True)
    assert [calls["g"](A, b.copy()) for A, b in [
        (np.array([[2.0, 0.0], [1.0, 1.0]]), np.ones(2)),
        (np.array([[0.0, 0.0], [1.0, 1.0]]), np.ones(2))]] == [True, False]


@pytest.mark.parametrize("text, message", [
    ("def f(a, out):\n    for i in range(3):\n        out[i] = a[i]\n", "For statement"),
    ("def f(a, out):\n    out[0] = a[5]\n", "index 0 of a is not a constant in range(4)"),
    ("def f(a, out):\n    out[0] = a[0, 1]\n", "a has 1 dimensions"),
    ("def f(a, out):\n    out[0] = math.gamma(a[0])\n", "math function gamma"),
    ("def f(a, out):\n    out[0] = y\n", "unknown name y"),
    ("def f(a, out):\n    out[0] = a[0] if a[1] else 1.0\n", "a[0] if a[1] else 1.0"),
    ("def f(a, out):\n    a = out\n", "unknown name out"),
    ("def f(a, out):\n    return 3\n", "only `return True/False`"),
])
def test_what_it_does_not_know_is_refused_by_name(text, message):
    with pytest.raises(native.Unsupported, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("[", r"\[").replace("]", r"\]")):
        native.translate(text, {"a": (4,), "out": (3,)}, "scooter_test_refused_")


def test_the_numba_intrinsic_refuses_an_output_that_is_not_contiguous(compiled):
    call = native.native_function("scooter_test_native_f", ["t", "a[]", "M[]", "R[]", "out[]"],
                                  False)

    @numba.njit
    def use(t, a, M, R, out):  # a and M are passed of any layout, out as it is
        call(t, np.ascontiguousarray(a), np.ascontiguousarray(M), np.ascontiguousarray(R), out)

    a, M, R = np.full(4, 0.5), np.ones((2, 3)), np.ones((2, 3, 2))
    out = np.zeros(3)
    use(0.5, a[::-1].copy()[::-1], M, R, out)          # inputs of any layout are made contiguous
    ref = np.zeros(3)
    _python("f")(0.5, a, M, R, ref)
    assert np.array_equal(out, ref)
    with pytest.raises(numba.core.errors.TypingError, match="out must be a C-contiguous"):
        use(0.5, a, M, R, np.zeros(6)[::2])


def test_cached_machine_code_is_verified_and_rebuilt(tmp_path):
    text = "def h(a, out):\n    out[0] = a[0]*a[0] + 1.0\n"
    shapes = {"a": (1,), "out": (1,)}
    builds, messages = [], []

    def build(prefix):
        def make():
            builds.append(prefix)
            return native.translate(text, shapes, prefix)[0]
        return make

    path = tmp_path / "h.bin"
    _addr, loaded = native.load_or_build(path, build("scooter_test_cache_a_"),
                                         ["scooter_test_cache_a_h"], say=messages.append)
    assert not loaded and path.exists() and len(builds) == 1
    data = path.read_bytes()
    for k, damaged in enumerate([data[:-7] + b"garbage",            # a changed byte
                                 data[:len(data) // 2],             # truncated
                                 data.replace(b'"version": "', b'"version": "0', 1),  # stale
                                 b"\x7fELF" + data[4:]]):          # not ours
        path.write_bytes(damaged)
        symbol = f"scooter_test_cache_b{k}_h"
        _addr, loaded = native.load_or_build(path, build(f"scooter_test_cache_b{k}_"), [symbol],
                                             say=messages.append)
        assert not loaded and len(builds) == 2 + k
        assert "damaged or stale" in messages[-1]
        out = np.zeros(1)
        native.python_callable(symbol, ["a[]", "out[]"], False)(np.array([3.0]), out)
        assert out[0] == 10.0
    # a sound file that lacks the function asked for is rebuilt too
    native.load_or_build(path, build("scooter_test_cache_c_"), ["scooter_test_cache_c_h"],
                         say=messages.append)
    assert "incomplete" in messages[-1] and len(builds) == 6
    # a good file is loaded, not rebuilt
    module = native.translate(text, shapes, "scooter_test_cache_d_")[0]
    path.write_bytes(native._serialize(native._compile(module, "d")))
    _addr, loaded = native.load_or_build(path, build("unused"), ["scooter_test_cache_d_h"])
    assert loaded and len(builds) == 6
    out = np.zeros(1)
    native.python_callable("scooter_test_cache_d_h", ["a[]", "out[]"], False)(np.array([2.0]), out)
    assert out[0] == 5.0
    # a symbol already published in this process: nothing to do
    assert native.load_or_build(tmp_path / "none.bin", build("x"),
                                ["scooter_test_cache_d_h"]) == ({}, True)
    assert len(builds) == 6 and not (tmp_path / "none.bin").exists()


def test_a_piece_it_cannot_translate_falls_back_to_numba(monkeypatch):
    """The module text then keeps the pieces as numba functions (NATIVE = False)."""
    from scooter.models.disc import rolling_disc_model as disc_model
    model = disc_model()

    def refuse(*args, **kwargs):
        raise native.Unsupported("line 7: math function gamma with 1 arguments")

    monkeypatch.setattr(native, "translate", refuse)
    text = numba_module.module_text(model, "k" * 64, native=True)
    assert "NATIVE = False" in text and "native_function(" not in text.split("KEY =")[1]
    assert '@njit(cache=True, error_model="numpy", no_cpython_wrapper=True)\ndef eval_dynamics(' \
        in text
    monkeypatch.undo()
    text = numba_module.module_text(model, "k" * 64, native=True)
    assert "NATIVE = True" in text and "def _text_eval_dynamics(" in text
    lines = text.splitlines()
    texts = [i for i, line in enumerate(lines) if line.startswith("def _text_")]
    assert len(texts) == len(numba_module.NATIVE_PIECES)
    assert not any(lines[i - 1].startswith("@") for i in texts)


def test_native_and_numba_pieces_agree_on_the_rolling_disc():
    """One model, both ways of compiling its pieces: the same right-hand side, bit for bit."""
    from scooter.models.disc import rolling_disc_model as disc_model
    model = disc_model()
    fast = nb.NumbaBackend(model, progress=False, native=True)
    slow = nb.NumbaBackend(model, progress=False, native=False)
    assert fast.native and not slow.native
    assert fast.module_path != slow.module_path
    rng = np.random.default_rng(7)
    p = np.array(model.data.parameter_values, dtype=float)
    for _ in range(20):
        y = rng.normal(scale=0.3, size=2 * fast.n)
        u = rng.normal(size=len(model.inputs))
        a, b = fast.rhs(0.2, y, p, u), slow.rhs(0.2, y, p, u)
        assert np.array_equal(a, b), np.max(np.abs(a - b))
    assert fast.native_path().exists() and "native-" in fast.native_path().name


@pytest.mark.parametrize("helper, message", [
    ("import sys; sys.exit(3)", "the second process failed (3)"),
    ("import time; time.sleep(60)", "the second process failed (no answer in 2 s)"),
])
def test_a_second_process_that_fails_or_hangs_leaves_the_work_to_the_first(
        helper, message, monkeypatch, tmp_path, capsys):
    """The integrator is compiled by a second process; if it fails, the backend does it."""
    import subprocess
    import sys
    from scooter.models.disc import rolling_disc_model
    model = rolling_disc_model()
    monkeypatch.setenv("SCOOTER_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("SCOOTER_PARALLEL_COMPILE", "1")
    monkeypatch.setattr(nb, "_SECOND_PROCESS_TIMEOUT", 2)
    started = []

    def second(path, key, entry):
        started.append(entry)
        return subprocess.Popen([sys.executable, "-c", helper])

    monkeypatch.setattr(nb, "_second_process", second)
    monkeypatch.setattr(pc.os, "cpu_count", lambda: 2)
    for name in [m for m in sys.modules if m.startswith(numba_module.MODULE_PREFIX)]:
        monkeypatch.delitem(sys.modules, name)     # a fresh module: nothing compiled yet
    be = nb.NumbaBackend(model, progress=True, native=True)
    err = capsys.readouterr().err
    assert started == ["dopri5,evaluate"] and message in err
    assert "compiled dopri5" in err and "compiled evaluate" in err   # compiled here instead
    y = np.zeros(2 * be.n)
    y[[str(s) for s in model.q].index("z")] = 0.3
    assert np.isfinite(be.rhs(0.0, y, np.array(model.data.parameter_values, float),
                              np.zeros(len(model.inputs)))).all()
    assert not cc.unverified_compiled(be.module_path)    # and the manifest records it


def test_no_second_process_when_switched_off_or_cached(monkeypatch, tmp_path):
    monkeypatch.setenv("SCOOTER_PARALLEL_COMPILE", "0")
    assert not pc.parallel_compile()
    monkeypatch.setenv("SCOOTER_PARALLEL_COMPILE", "1")
    monkeypatch.setattr(pc.os, "cpu_count", lambda: 1)
    assert not pc.parallel_compile()
    monkeypatch.setattr(pc.os, "cpu_count", lambda: 2)
    assert pc.parallel_compile()


def test_the_written_out_assembly_and_right_side_are_the_loops_to_the_last_bit():
    """``assemble`` and ``right_side`` (generated, straight-line) and their kernels of loops
    (used when numba compiles the pieces) do the same operations in the same order: same
    bits, on the bicycle, whose frame and fork have off-diagonal inertia (``Mhat[i, j]``,
    ``i != j``). They equal the dense ``L^T Mhat L``, ``L^T (Qhat + Qhat_v - Mhat lqd)`` and
    ``gamma = -Ddot qd - Edot - 2 alpha (D qd + E) - beta^2 [C; 0]`` to rounding."""
    import inspect

    from scooter.backends import codegen, numba_kernels
    from scooter.models.bicycle import bicycle_model
    source, _ = codegen.pieces_source(bicycle_model())
    space = {"math": math, "np": np}
    exec(source, space)  # noqa: S102 - our own generated text
    for kernel in (numba_kernels.assemble_loops, numba_kernels.right_side_loops):
        exec(inspect.getsource(kernel), space)  # noqa: S102
    n, nb6 = space["N"], space["NB6"]
    assert any(i != j for i, j in zip(space["MHAT_I"], space["MHAT_J"]))
    rng = np.random.default_rng(3)
    L = np.zeros((nb6, n))
    for i in range(nb6):
        cols = space["L_COLS"][space["L_ROWPTR"][i]:space["L_ROWPTR"][i + 1]]
        L[i, cols] = rng.normal(size=len(cols))
    Mhat = np.zeros((nb6, nb6))
    Mhat[space["MHAT_I"], space["MHAT_J"]] = rng.uniform(0.5, 2.0, size=len(space["MHAT_I"]))
    Mhat = 0.5 * (Mhat + Mhat.T)
    lqd, Qhat, Qhat_v = rng.normal(size=(3, nb6))
    out = []
    for name in ("assemble", "assemble_loops"):
        r, Mq, f = np.zeros(nb6), np.zeros((n, n)), np.zeros(n)
        space[name](L, lqd, Mhat, Qhat, Qhat_v, r, Mq, f)
        out.append((Mq, f))
    (M1, f1), (M2, f2) = out
    assert np.array_equal(M1, M2) and np.array_equal(f1, f2)
    assert np.allclose(M1, L.T @ Mhat @ L, rtol=1e-13, atol=1e-13)
    assert np.allclose(f1, L.T @ (Qhat + Qhat_v - Mhat @ lqd), rtol=1e-13, atol=1e-13)

    m, mh = space["M"], space["MH"]
    text = source[source.index("def right_side("):]
    text = text[:text.index("\ndef ")]
    D = np.zeros((m, n))             # random on the pattern the generated text reads
    for i, j in {tuple(map(int, ij)) for ij in re.findall(r"D\[(\d+), (\d+)\]", text)}:
        D[i, j] = rng.normal()
    assert np.count_nonzero(D) > m
    qd, E, Ddot_qd, Edot = rng.normal(size=n), *rng.normal(size=(3, m))
    C = rng.normal(size=mh)
    sides = []
    for name in ("right_side", "right_side_loops"):
        b = np.zeros(n + m)
        space[name](qd, 7.0, 11.0, C, D, E, Ddot_qd, Edot, f1, b)
        sides.append(b)
    assert np.array_equal(sides[0], sides[1])
    expected = np.concatenate([f1, -Ddot_qd - Edot - 14.0 * (D @ qd + E)
                               - 121.0 * np.concatenate([C, np.zeros(m - mh)])])
    np.testing.assert_allclose(sides[0], expected, rtol=1e-13, atol=1e-13)
