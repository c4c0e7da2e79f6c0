"""The fast backend (book section 10.3): same numbers as lambdify, compiled integrator, caches.

The first test run in a fresh cache folder compiles the backend (about half a
minute); later runs load it from the cache.
"""
import os
import shutil
import subprocess
import sys
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from scooter.toolkit import cache
from scooter.backends import DEFAULT_BACKEND, available_backends, get_backend
from scooter.backends import compiled_cache as cc
from scooter.backends import numba_backend as nb
from scooter.models.initial import scooter_initial_state
from scooter_fixtures import lambdify_backend, model  # noqa: F401 (shared fixtures)
from scooter.models.parameters import Parameters
from scooter.models.scenarios import get_scenario, scenario_names
from scooter.analysis.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def numba_backend(model):
    return get_backend("numba", model, progress=False)


def _initial(backend, name):
    sc = get_scenario(name)
    params = Parameters()
    q0, qd0 = scooter_initial_state(backend, params, sc.speed, sc.inputs(0.0))
    return sc, params.vector(), q0, qd0


def _random_states(sc, q0, qd0, count, seed):
    """States near the initial state and inputs near the scenario's at a random time."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = q0 + rng.normal(scale=0.05, size=q0.size)
        qd = qd0 + rng.normal(scale=0.5, size=qd0.size)
        t = rng.uniform(0.0, sc.t_end)
        u = sc.inputs(t) + rng.normal(scale=0.5, size=8)
        yield t, q, qd, u


def test_registered_and_default():
    assert "numba" in available_backends()
    assert DEFAULT_BACKEND == "numba"


@pytest.mark.parametrize("name", scenario_names())
def test_rhs_agrees_with_lambdify_at_100_random_states(name, numba_backend, lambdify_backend):
    sc, p, q0, qd0 = _initial(lambdify_backend, name)
    for t, q, qd, u in _random_states(sc, q0, qd0, 100, seed=zlib.crc32(name.encode())):
        y = np.concatenate([q, qd])
        ref = lambdify_backend.rhs(t, y, p, u)
        got = numba_backend.rhs(t, y, p, u)
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
        ref_lam = lambdify_backend.accelerations(t, q, qd, p, u)[1]
        got_lam = numba_backend.accelerations(t, q, qd, p, u)[1]
        np.testing.assert_allclose(got_lam, ref_lam, rtol=1e-10,
                                   atol=1e-10 * np.abs(ref_lam).max())


def test_every_hook_agrees_with_lambdify(numba_backend, lambdify_backend):
    sc, p, q0, qd0 = _initial(lambdify_backend, "rider-pitch")
    for t, q, qd, u in _random_states(sc, q0, qd0, 5, seed=7):
        for a, b in zip(numba_backend.mass_matrix_and_forces(t, q, qd, p, u),
                        lambdify_backend.mass_matrix_and_forces(t, q, qd, p, u)):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
        for a, b in zip(numba_backend.constraint_terms(t, q, qd, p, u),
                        lambdify_backend.constraint_terms(t, q, qd, p, u)):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * max(np.abs(b).max(), 1))
        np.testing.assert_allclose(numba_backend.body_positions(q, p),
                                   lambdify_backend.body_positions(q, p), atol=1e-13)
        np.testing.assert_allclose(numba_backend.body_rotations(q, p),
                                   lambdify_backend.body_rotations(q, p), atol=1e-13)
        pn, pl = numba_backend.points(q, p), lambdify_backend.points(q, p)
        assert list(pn) == list(pl)
        for k in pl:
            np.testing.assert_allclose(pn[k], pl[k], atol=1e-13)
        assert numba_backend.potential_energy(q, p) == pytest.approx(
            lambdify_backend.potential_energy(q, p), rel=1e-13)
        assert numba_backend.energy(t, q, qd, p, u) == pytest.approx(
            lambdify_backend.energy(t, q, qd, p, u), rel=1e-12)
        np.testing.assert_allclose(numba_backend.residuals(t, q, qd, p, u),
                                   lambdify_backend.residuals(t, q, qd, p, u), rtol=1e-12,
                                   atol=1e-12)


def test_sample_gives_what_the_hooks_give(numba_backend, lambdify_backend):
    sc, p, q0, qd0 = _initial(lambdify_backend, "motor")
    for t, q, qd, u in _random_states(sc, q0, qd0, 3, seed=3):
        s = numba_backend.sample(t, q, qd, p, u)
        lam = lambdify_backend.accelerations(t, q, qd, p, u)[1]
        np.testing.assert_allclose(s["lam"], lam, rtol=1e-10, atol=1e-10 * np.abs(lam).max())
        np.testing.assert_allclose(s["residual"], lambdify_backend.residuals(t, q, qd, p, u),
                                   rtol=1e-12, atol=1e-12)
        assert s["energy"] == pytest.approx(lambdify_backend.energy(t, q, qd, p, u), rel=1e-12)
        np.testing.assert_allclose(s["positions"], lambdify_backend.body_positions(q, p),
                                   atol=1e-13)
        np.testing.assert_allclose(s["rotations"], lambdify_backend.body_rotations(q, p),
                                   atol=1e-13)
        for k, v in lambdify_backend.points(q, p).items():
            np.testing.assert_allclose(s["points"][k], v, atol=1e-13)


def test_singular_matrix_raises_like_numpy(numba_backend, model):
    p = np.zeros(len(model.parameters))         # no mass, no geometry: M = 0 and D = 0
    q = np.zeros(17)
    with pytest.raises(np.linalg.LinAlgError):
        numba_backend.accelerations(0.0, q, q, p, np.zeros(8))



@pytest.mark.parametrize("which, message", [
    ("y", "the state y must have 34 entries, got 33"),
    ("p", "the parameter vector p must have"),
    ("u", "the input vector u must have"),
])
def test_arguments_of_the_wrong_length_are_named_not_read(numba_backend, model, which, message):
    """The generated pieces index without checks, so ``evaluate`` checks every length first:
    a short ``p`` or ``u`` would otherwise be read past its end."""
    y = np.zeros(34)
    p = np.array(model.data.parameter_values, dtype=float)
    u = np.zeros(len(model.inputs))
    args = {"y": y, "p": p, "u": u}
    args[which] = args[which][:-1]
    with pytest.raises(ValueError, match=message):
        numba_backend.rhs(0.0, args["y"], args["p"], args["u"])
    q = args["y"][:17] if which == "y" else y[:17]
    if which != "y":
        with pytest.raises(ValueError, match=message):
            numba_backend.mass_matrix_and_forces(0.0, q, q, args["p"], args["u"])

def test_rhs_is_fast(numba_backend, lambdify_backend):
    sc, p, q0, qd0 = _initial(numba_backend, "constant-speed")
    y, u = np.concatenate([q0, qd0]), np.zeros(8)
    times = []
    for _ in range(2000):
        t0 = time.perf_counter()
        numba_backend.rhs(0.0, y, p, u)
        times.append(time.perf_counter() - t0)
    # the target is 20 us on an idle machine; leave room for a loaded test machine
    assert np.median(times) < 100e-6


@pytest.mark.parametrize("name", ["constant-speed", "rider-pitch"])
def test_trajectories_agree_with_lambdify(name, model):
    kw = dict(model=model, integrator="scipy", progress=False, t_end=2.0, rtol=1e-10, atol=1e-10)
    ref = simulate(name, backend="lambdify", **kw)
    got = simulate(name, backend="numba", **kw)
    assert got.t.shape == ref.t.shape
    assert np.abs(got.q - ref.q).max() < 1e-6
    assert np.abs(got.qd - ref.qd).max() < 1e-6
    np.testing.assert_allclose(got.lam, ref.lam, atol=1e-6 * np.abs(ref.lam).max())


@pytest.mark.parametrize("name", scenario_names())
def test_compiled_integrator_matches_scipy_stepping(name, model):
    kw = dict(model=model, backend="numba", progress=False, t_end=2.0)
    ref = simulate(name, integrator="scipy", **kw)
    got = simulate(name, integrator="auto", **kw)
    assert got.meta["integrator"] == "compiled"
    assert got.t.shape == ref.t.shape
    np.testing.assert_allclose(got.t, ref.t, atol=1e-8)
    assert np.abs(got.q - ref.q).max() < 1e-5
    assert np.abs(got.qd - ref.qd).max() < 1e-4
    # the same step-size control: the step counts agree to a few per cent
    assert abs(got.meta["n_steps"] - ref.meta["n_steps"]) <= 0.03 * ref.meta["n_steps"] + 2
    assert abs(got.meta["n_rhs"] - ref.meta["n_rhs"]) <= 0.05 * ref.meta["n_rhs"] + 12
    assert got.fall_reason == ref.fall_reason
    if ref.fell:
        assert got.fell_at == pytest.approx(ref.fell_at, abs=1e-6)


def test_compiled_integrator_detects_the_fall(model):
    kw = dict(model=model, backend="numba", progress=False, amplitude=0.5, omega=1.0)
    ref = simulate("rider-roll", integrator="scipy", **kw)
    got = simulate("rider-roll", **kw)
    assert got.fell and ref.fell
    assert got.fall_reason == ref.fall_reason
    assert got.fell_at == pytest.approx(ref.fell_at, abs=1e-6)
    assert got.t[-1] == pytest.approx(got.fell_at)
    np.testing.assert_allclose(got.q[-1], ref.q[-1], atol=1e-5)


def test_compiled_integrator_failure_is_reported(model, numba_backend):
    sc, p, q0, qd0 = _initial(numba_backend, "constant-speed")
    y0 = np.concatenate([q0, qd0])
    y0[20] = np.nan                              # a non-finite speed: the first rhs fails
    out = nb.NumbaBackend.integrate(
        numba_backend, sc, p, y0, np.linspace(0, 1, 11), alpha=50.0, beta=50.0, rtol=1e-7,
        atol=1e-9, max_roll=np.pi / 4, liftoff_tolerance=8.0, method="RK45",
        say=lambda msg: None)
    T, Y, fell_at, reason, n_steps, n_rhs = out
    assert fell_at == 0.0 and reason.startswith("the integrator failed")
    assert T.shape == (1,) and n_steps == 0


def test_other_methods_fall_back_to_scipy(model):
    r = simulate("constant-speed", backend="numba", model=model, method="RK23", t_end=0.05,
                 progress=False)
    assert r.meta["method"] == "RK23" and not r.fell


def test_progress_is_printed(model, capsys):
    simulate("constant-speed", backend="numba", model=model, t_end=0.2)
    err = capsys.readouterr().err
    assert err.count("(compiled)") == 10


# -- caches ---------------------------------------------------------------------------------
def test_generated_module_lives_in_the_cache_folder(model, tmp_path, monkeypatch):
    monkeypatch.setenv("SCOOTER_CACHE_DIR", str(tmp_path))
    path = nb.generated_module_path(model)
    assert path.parent.parent == tmp_path
    key = nb.module_key(model)
    assert key == nb.module_key(model) and key[:24] in path.name


def test_corrupt_generated_source_is_rebuilt_and_cache_clear_empties(model, tmp_path,
                                                                    monkeypatch, capsys):
    monkeypatch.setenv("SCOOTER_CACHE_DIR", str(tmp_path))
    path = nb.generated_module_path(model)
    assert nb.ensure_module_file(model)
    assert not nb.ensure_module_file(model)          # valid: kept
    text = path.read_text()
    compile(text, str(path), "exec")                 # it is Python
    assert "def eval_dynamics(" in text and "def dopri5(" in text
    path.write_text(text[: len(text) // 2])          # truncated by a crash
    assert nb.ensure_module_file(model)
    assert "corrupt" in capsys.readouterr().err
    assert path.read_text() == text
    path.write_text(text.replace("x0 = ", "x0 = 2*", 1))   # edited
    assert nb.ensure_module_file(model)
    assert path.read_text() == text
    assert len(cache.clear().removed) >= 1
    assert not any(tmp_path.iterdir())


def _copy_cache(src: Path, dst: Path, model):
    """The derived model and the compiled module folder, keeping modification times."""
    dst.mkdir(parents=True, exist_ok=True)
    for f in src.glob("derived-*.json"):
        shutil.copy2(f, dst / f.name)
    folder = nb.generated_module_path(model).parent
    shutil.copytree(folder, dst / folder.name, copy_function=shutil.copy2)
    return dst / folder.name


def test_fresh_process_loads_caches_and_survives_a_corrupt_numba_cache(model, numba_backend,
                                                                       tmp_path):
    folder = _copy_cache(cache.cache_dir(), tmp_path / "cache", model)
    index = sorted((folder / "__pycache__").glob("*.buffer_size-*.nbi"))
    assert index
    index[0].write_bytes(b"garbage")
    code = ("import time; t0 = time.perf_counter()\n"
            "import numpy as np\n"
            "from scooter.backends import get_backend\n"
            "from scooter.models.initial import scooter_initial_state\n"
            "from scooter.models.parameters import Parameters\n"
            "from scooter.models.model import scooter_model\n"
            "be = get_backend('numba', scooter_model())\n"
            "q0, qd0 = scooter_initial_state(be, Parameters(), 5.0, np.zeros(8))\n"
            "dy = be.rhs(0.0, np.concatenate([q0, qd0]), Parameters().vector(), np.zeros(8))\n"
            "print(dy.shape, time.perf_counter() - t0)\n")
    env = dict(os.environ, SCOOTER_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.startswith("(34,)")
    assert "failed its checksum" in proc.stderr       # caught before numba read it
    assert "compiled buffer_size" in proc.stderr
    assert "compiled evaluate" not in proc.stderr     # the rest came from the cache


def _garble_machine_code(path: Path, fill: bytes) -> None:
    """Overwrite the executable sections of the ELF object inside a numba ``.nbc`` file.

    Before issue 12.1 was fixed, zeros there made the next run die of SIGSEGV and
    0xff bytes of SIGILL (the pickle around the code stays readable).
    """
    import struct
    blob = bytearray(path.read_bytes())
    i = blob.find(b"\x7fELF")
    assert i >= 0
    shoff = struct.unpack_from("<Q", blob, i + 0x28)[0]
    shentsize, shnum = struct.unpack_from("<HH", blob, i + 0x3A)
    garbled = 0
    for k in range(shnum):
        _name, _kind, flags, _addr, off, size = struct.unpack_from(
            "<IIQQQQ", blob, i + shoff + k * shentsize)
        if flags & 0x4 and size:                       # SHF_EXECINSTR: machine code
            blob[i + off:i + off + size] = fill * size
            garbled += size
    assert garbled
    path.write_bytes(bytes(blob))


def test_damaged_machine_code_is_never_loaded(model, numba_backend, tmp_path):
    """Machine code overwritten with zeros (issue 12.1: SIGSEGV in every later run)."""
    folder = _copy_cache(cache.cache_dir(), tmp_path / "cache", model)
    module = folder / nb.generated_module_path(model).name
    assert not cc.unverified_compiled(module)          # the copy is what was recorded
    (ev,) = (folder / "__pycache__").glob("*.evaluate-*.nbc")
    (bs,) = (folder / "__pycache__").glob("*.buffer_size-*.nbc")
    _garble_machine_code(ev, b"\xff")
    _garble_machine_code(bs, b"\x00")
    bad = cc.unverified_compiled(module)
    assert sorted(cc._function_of(module, f) for f in bad) == ["buffer_size", "evaluate"]
    # evaluate's recompilation is the slow one: in the subprocess only buffer_size is damaged
    ev.write_bytes((numba_backend.module_path.parent / "__pycache__" / ev.name).read_bytes())
    env = dict(os.environ, SCOOTER_CACHE_DIR=str(tmp_path / "cache"))
    cmd = [sys.executable, "-m", "scooter", "simulate", "constant-speed", "--t-end", "0.05",
           "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-2000:])   # not -11 (SIGSEGV)
    lines = [ln for ln in proc.stderr.splitlines() if "checksum" in ln]
    assert len(lines) == 1 and "buffer_size" in lines[0] and "evaluate" not in lines[0]
    assert "completed without a fall" in proc.stdout
    assert not cc.unverified_compiled(module)          # recompiled and recorded anew
    again = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
    assert again.returncode == 0 and "checksum" not in again.stderr


# -- the generated sparse solve ---------------------------------------------------------------
def _sparse_solve(numba_backend):
    """The compiled ``sparse_solve`` (native machine code), callable from Python."""
    return numba_backend.native_piece("sparse_solve")


def test_sparse_solve_matches_dense_lu_and_refuses_bad_pivots(numba_backend):
    solve = _sparse_solve(numba_backend)
    sc, p, q0, qd0 = _initial(numba_backend, "rider-roll")
    rng = np.random.default_rng(11)
    n = numba_backend.n
    for t, q, qd, u in _random_states(sc, q0, qd0, 10, seed=3):
        Mq, _ = numba_backend.mass_matrix_and_forces(t, q, qd, p, u)
        D = numba_backend.constraint_terms(t, q, qd, p, u)[1]
        A = np.block([[Mq, D.T], [D, np.zeros((D.shape[0], D.shape[0]))]])
        b = rng.normal(size=A.shape[0])
        x = b.copy()
        assert solve(Mq, D, x)                   # near the upright states: the static pivots
        ref = np.linalg.solve(A, b)
        np.testing.assert_allclose(x, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    b = np.arange(n + D.shape[0], dtype=float)
    x = b.copy()
    assert not solve(np.zeros_like(Mq), np.zeros_like(D), x)    # a zero pivot: refused
    assert np.array_equal(x, b)                                  # ... and b untouched


def test_rhs_agrees_with_lambdify_far_from_upright(numba_backend, lambdify_backend):
    """Far from the upright states the static pivots are often refused: dense LU then."""
    solve = _sparse_solve(numba_backend)
    sc, p, q0, qd0 = _initial(lambdify_backend, "constant-speed")
    rng = np.random.default_rng(5)
    refused = 0
    for _ in range(20):
        q = q0 + rng.normal(scale=0.5, size=q0.size)
        qd = qd0 + rng.normal(scale=0.5, size=qd0.size)
        u = rng.normal(scale=0.5, size=8)
        Mq, _ = numba_backend.mass_matrix_and_forces(0.0, q, qd, p, u)
        D = numba_backend.constraint_terms(0.0, q, qd, p, u)[1]
        refused += not solve(Mq, D, np.zeros(Mq.shape[0] + D.shape[0]))
        y = np.concatenate([q, qd])
        ref = lambdify_backend.rhs(0.0, y, p, u)
        np.testing.assert_allclose(numba_backend.rhs(0.0, y, p, u), ref, rtol=1e-10,
                                   atol=1e-10 * np.abs(ref).max())
    assert 0 < refused < 20                       # both paths were taken


def test_the_integrators_right_hand_side_is_the_backends_bit_for_bit():
    """``dopri5`` calls ``rhs_c`` by its address (book section 10.3); called here through
    ctypes with no inputs, it gives the numbers of ``backend.rhs`` (``evaluate``) to the bit,
    and its multipliers those of ``backend.accelerations``."""
    import ctypes
    from scooter.models.disc import rolling_disc_model
    model = rolling_disc_model()
    be = nb.NumbaBackend(model, progress=False)
    mod = be._mod
    assert be._rhs_address == mod.rhs_c.address != 0
    rng = np.random.default_rng(3)
    p = np.array(model.data.parameter_values, dtype=float)
    spec = np.array([0.0, -1.0, -1.0, 0.0, 0.0, -1.0, 1.0])        # no inputs: u = 0
    u0 = np.zeros(len(model.inputs))
    buf, row = np.zeros(mod.buffer_size()), np.zeros(be.n + be.m)

    def ptr(a):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    for _ in range(10):
        y = rng.normal(scale=0.3, size=2 * be.n)
        dy, lam, u = np.full(2 * be.n, np.nan), np.full(be.m, np.nan), np.full(len(u0), 7.0)
        status = mod.rhs_c.cfunc.ctypes(0.3, ptr(y), ptr(dy), ptr(lam), ptr(p), ptr(spec),
                                        spec.size, 50.0, 50.0, ptr(buf), ptr(row), ptr(u))
        assert status == 0 and np.array_equal(u, u0)
        assert np.array_equal(dy, be.rhs(0.3, y, p, u0))
        assert np.array_equal(lam, be.accelerations(0.3, y[:be.n], y[be.n:], p, u0)[1])


def test_a_function_called_by_address_refuses_arrays_it_cannot_pass():
    from numba import njit
    from numba.core.errors import TypingError
    from scooter.backends.native import function_at_address
    call = function_at_address(("x", "a[]", "n:i"))

    @njit
    def strided(address, a):
        return call(address, 1.0, a[::2], 3)

    with pytest.raises(TypingError, match="a must be a C-contiguous float64 array"):
        strided(0, np.zeros(4))
    with pytest.raises(ValueError, match="bad names"):
        function_at_address(("address",))
