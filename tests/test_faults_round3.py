"""Issue 22: reliability round 3, each fault reproduced with what a user expects.

Before: LQR designs in threads changed a shared, cached ``ReducedEquations``
(its inputs and its Newton warm start), so A and B came out 3 % wrong, in the
threads and for the rest of the process, and two consecutive designs differed
by 1e-14.
"""
import os
import shutil
import sys
import threading

import numpy as np
import pytest

from scooter.analysis.control import state_space
from fault_tools import in_threads as _in_threads


# -- 22.1: LQR design in threads, and independent of call history -------------------------
def test_state_space_in_threads_and_after_matches_a_fresh_sequence():
    speeds = (2.0, 5.0, 8.0, 11.0)

    def design(v):
        return [(ss.A.copy(), ss.B.copy()) for ss in (state_space("scooter", v),
                                                       state_space("scooter", v + 0.5))]
    first = [design(v) for v in speeds]
    threaded = _in_threads(design, [(v,) for v in speeds])
    after = [design(v) for v in reversed(speeds)][::-1]       # another call history
    for a, b, c in zip(first, threaded, after):
        for (A1, B1), (A2, B2), (A3, B3) in zip(a, b, c):
            np.testing.assert_array_equal(A1, A2)
            np.testing.assert_array_equal(B1, B2)
            np.testing.assert_array_equal(A1, A3)
            np.testing.assert_array_equal(B1, B3)
    # the steer torque drives the steer acceleration only (B = [0, 0, *, *])
    A, B = first[1][0]
    assert B[3, 0] > 0 and np.abs(B[:2]).max() == 0.0


# -- 22.7: a numerical failure is not a fall: status in meta and in the exit code ---------
def _meta(path):
    import json
    return json.loads(str(np.load(path)["meta"]))


def _last_error(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    errors = [line for line in err if line.startswith("error: ")]
    assert len(errors) == 1, err
    return errors[0]


@pytest.mark.parametrize("argv", [
    ["simulate", "constant-speed", "--max-steps", "1"],
    ["simulate", "constant-speed", "--t-end", "0.2", "--min-step", "0.1"],
    ["simulate", "--model", "benchmark-bicycle", "--backend", "lambdify", "--max-steps", "1"],
])
def test_numerical_failure_exits_3_with_status_failed(argv, tmp_path, capsys):
    from scooter.faces.cli import EXIT_FAILED, main
    out = tmp_path / "run.npz"
    assert main([*argv, "--quiet", "--output", str(out)]) == EXIT_FAILED == 3
    assert "failed numerically" in _last_error(capsys)
    meta = _meta(out)
    assert meta["status"] == "failed" and meta["fell_at"] is not None


def test_physical_events_keep_exit_0_and_say_which(tmp_path, capsys):
    from scooter.faces.cli import main
    out = tmp_path / "roll.npz"
    assert main(["simulate", "rider-roll", "--quiet", "--output", str(out)]) == 0
    assert _meta(out)["status"] == "fell"
    assert "FELL at" in capsys.readouterr().out
    # without dampers the thesis' unloaded start lifts the front wheel (chapter 8)
    assert main(["simulate", "constant-speed", "--set", "d4=0", "--set", "d6=0", "--t-end",
                 "0.3", "--quiet", "--output", str(out)]) == 0
    meta = _meta(out)
    assert meta["status"] == "lift-off" and "front wheel left the ground" in meta["fall_reason"]
    assert main(["simulate", "constant-speed", "--t-end", "0.3", "--quiet", "--output",
                 str(out)]) == 0
    assert _meta(out)["status"] == "completed"


# -- 22.8: the run's health, and a warning past limits a default run never reaches --------
def test_loose_tolerances_warn_in_one_line_each(tmp_path, capsys):
    from scooter.backends.integration import HEALTH_LIMITS
    from scooter.faces.cli import main
    out = tmp_path / "loose.npz"
    assert main(["simulate", "constant-speed", "--rtol", "0.1", "--atol", "1", "--t-end",
                 "0.5", "--quiet", "--output", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err and all(line.startswith("warning: ") for line in err), err
    assert any("rolling constraints are violated" in line for line in err)
    health = _meta(out)["health"]
    assert health["max_nonholonomic_residual"] > 10 * HEALTH_LIMITS["nonholonomic"]
    assert health["warnings"]


def test_conservative_run_records_its_energy_drift():
    """No dampers, no inputs: energy is conserved, and a drift past the limit is named."""
    import math
    from scooter.analysis.simulate import HealthWarning, simulate
    from scooter.backends.integration import HEALTH_LIMITS
    from scooter.models.parameters import Parameters
    free = Parameters(d4=0.0, d6=0.0)
    good = simulate("constant-speed", params=free, t_end=2.0, liftoff_tolerance=math.inf,
                    progress=False)
    h = good.meta["health"]
    assert h["conservative"] and not h["warnings"]
    assert h["energy_drift_relative"] < 1e-2 * HEALTH_LIMITS["energy_drift"]
    with pytest.warns(HealthWarning, match="energy of a conservative run drifted"):
        bad = simulate("constant-speed", params=free, t_end=2.0, liftoff_tolerance=math.inf,
                       alpha=0.0, beta=0.0, rtol=1e-2, atol=1e-3, progress=False)
    assert bad.meta["health"]["energy_drift_relative"] > 10 * HEALTH_LIMITS["energy_drift"]
    damped = simulate("constant-speed", t_end=0.3, progress=False).meta["health"]
    assert not damped["conservative"] and damped["energy_drift_J"] is None


@pytest.mark.parametrize("scenario", ["constant-speed", "motor", "brake", "rider-pitch",
                                      "rider-roll", "lane-change", "turn"])
def test_default_runs_stay_far_below_the_health_limits(scenario):
    from scooter.analysis.simulate import simulate
    from scooter.backends.integration import HEALTH_LIMITS
    h = simulate(scenario, progress=False).meta["health"]
    assert not h["warnings"]
    assert h["max_holonomic_residual"] < 1e-2 * HEALTH_LIMITS["holonomic"]
    assert h["max_nonholonomic_residual"] < 1e-2 * HEALTH_LIMITS["nonholonomic"]


# -- 22.9: the brake opposes the wheel's spin and holds it at rest -------------------------
def test_brake_stops_the_scooter_and_holds_it():
    """Before: ``-K t`` whatever the wheel did drove the scooter back to -3.8 m/s."""
    from scooter.analysis.simulate import simulate
    run = simulate("brake", t_end=20.0, progress=False)
    x2d, spin = run["x2_d"], run["theta54_d"]
    stopped = np.nonzero(x2d < 0.01)[0][0]
    assert 10.0 < run.t[stopped] < 11.5                  # the thesis' ramp stops it after 10 s
    after = run.t > run.t[stopped] + 0.5
    still = after & (np.abs(run["psi2"]) < 1e-4) & (np.abs(run["phi2"]) < 1e-4)
    assert run.t[still].max() - run.t[still].min() > 1.0  # at rest for more than 1 s
    assert np.abs(x2d[still]).max() < 5e-3                # m/s
    assert np.abs(spin[still]).max() < 0.05               # rad/s: 5 mm/s at the rim, settling
    # then the handlebar of the stationary scooter, which nobody holds, flops round (the
    # steer stop, issue 22.16, with the deck upright): the brake still holds the wheel to a
    # creep (the friction law is smooth), never a backward drive
    assert np.abs(spin[after]).max() < 0.1 and run.meta["status"] == "steer-stop"
    assert np.abs(run["phi2"]).max() < 0.01 and run.fell_at > run.t[stopped] + 2.0


def test_brake_law_leaves_the_thesis_run_unchanged():
    """Over the thesis' 10 s the wheel spins above 19 w_0, where tanh is 1 to the last bit."""
    from scooter.analysis.simulate import simulate
    from scooter.backends import get_backend
    from scooter.models.model import COORDINATES, INPUTS
    from scooter.models.scenarios import BRAKE_HOLD_RATE, get_scenario
    run = simulate("brake", progress=False)
    assert run.meta["status"] == "completed"
    np.testing.assert_array_equal(run.u[:, INPUTS.index("tau")], -run.t)   # tau = -K t, K = 1
    assert run["theta54_d"].min() > 19 * BRAKE_HOLD_RATE
    assert run["x2"][-1] == pytest.approx(35.0, abs=0.5)       # MODEL.md: x2(10) = 35 m
    assert run["x2_d"][-1] == pytest.approx(0.5, abs=0.05)     # x2dot(10) = 0.5 m/s
    # the compiled kernel applies the same law as Python, in both directions of spin
    sc = get_scenario("brake")
    from scooter.models.model import scooter_model
    be = get_backend("numba", scooter_model(progress=False), progress=False)
    spec = sc.compiled_inputs(be.model)
    rng = np.random.default_rng(9)
    n, i_w = len(COORDINATES), COORDINATES.index("theta54")
    u = np.zeros(len(INPUTS))
    for w in (-3.0, -0.05, 0.0, 0.02, 0.3, 40.0):
        y = rng.normal(scale=0.1, size=2 * n)
        y[n + i_w] = w
        t = float(rng.uniform(0, 20))
        be._mod.inputs_at(t, y, spec, u)
        np.testing.assert_allclose(u, sc.inputs_at(t, y[:n], y[n:]), rtol=1e-14, atol=1e-15)
        assert u[0] * w <= 0                                # opposes the spin


# -- 22.14: the cache's trust model: every compiled file in the manifest -----------------
def test_edited_native_code_with_its_own_hash_fixed_is_discarded(tmp_path):
    """Before: a ``.bin`` edited with its embedded SHA-256 fixed loaded with wrong numbers."""
    import hashlib
    import json
    import shutil
    from scooter.backends import get_backend
    from scooter.backends import compiled_cache as nb
    from scooter.models.model import scooter_model
    model = scooter_model(progress=False)
    be = get_backend("numba", model, progress=False)
    if not be.native:
        pytest.skip("the native pieces are switched off (SCOOTER_NATIVE=0)")
    folder = tmp_path / be.module_path.parent.name
    shutil.copytree(be.module_path.parent, folder)
    path = folder / be.module_path.name
    (binary,) = [f for f in nb._compiled_files(path) if f.suffix == ".bin"]
    assert binary.name in nb.read_manifest(path)                 # recorded with the rest
    assert nb.unverified_compiled(path) == []
    data = binary.read_bytes()
    magic_end = data.index(b"{")
    head_end = data.index(b"\n", magic_end)
    head = json.loads(data[magic_end:head_end])
    body = bytearray(data[head_end + 1:])
    body[len(body) // 2] ^= 0xFF                                  # the machine code changed
    head["sha256"] = hashlib.sha256(bytes(body)).hexdigest()      # and its own hash fixed up
    binary.write_bytes(data[:magic_end] + json.dumps(head).encode() + b"\n" + bytes(body))
    assert nb.unverified_compiled(path) == [binary]
    assert nb.discard_unverified(path) == ["native"]
    assert not binary.exists()                                    # rebuilt on the next run
    assert all(f.exists() for f in nb._compiled_files(path))      # numba's files are kept


# -- 22.2: the cache fills up (or goes read-only) during a cold build ---------------------
def test_a_full_cache_during_the_build_gives_one_line_and_the_build_goes_on(tmp_path, capsys):
    """numba's save of a compiled function fails with ENOSPC: before, exit 1 after a
    misleading "unreadable; recompiling"; now one line, and the function compiles on."""
    import errno
    import types
    from scooter.backends import numba_backend as nb
    from scooter.toolkit import cache
    saved = []

    class Dispatcher:
        signatures = []
        stats = types.SimpleNamespace(cache_hits=0)

        def __init__(self):
            self._cache = types.SimpleNamespace(save_overload=self._save)

        def _save(self, sig, data):
            raise OSError(errno.ENOSPC, "No space left on device")

        def __call__(self):
            self.signatures = ["compiled"]                # numba adds the overload first
            self._cache.save_overload("sig", "data")      # then saves it: full disk
            saved.append(True)

    module = types.ModuleType("fake_module")
    module.evaluate = Dispatcher()
    module.KERNEL_OPT = 1                                 # as every generated module says
    be = object.__new__(nb.NumbaBackend)
    be.module_path = tmp_path / "numba-x" / "mod.py"
    be._cache_mode = "writable"
    be._say = lambda msg: None
    cache._WARNED.clear()
    be._compile_one(module, "evaluate", module.evaluate, 1, 1)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0] and "goes on" in err[0], err
    assert be._cache_mode == "unsaved"                    # nothing is blessed in a manifest
    module.evaluate.signatures = []
    be._compile_one(module, "evaluate", module.evaluate, 1, 1)     # saving is off now
    assert saved and capsys.readouterr().err == ""


# -- 22.3: SIGTERM is handled as Ctrl-C ---------------------------------------------------
def test_sigterm_prints_one_line_exits_143_and_leaves_nothing(tmp_path):
    import signal
    import subprocess
    import time
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "out"
    out.mkdir()
    cmd = [sys.executable, "-m", "scooter", "simulate", "constant-speed", "--t-end", "20",
           "--integrator", "DOP853",                  # the scipy loop: slow enough to stop
           "--output", str(out / "run.npz"), "--plot", str(out / "run.png")]
    proc = subprocess.Popen(cmd, cwd=root, stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 600
    line = ""
    while "[simulate constant-speed] t =" not in line and time.monotonic() < deadline:
        line = proc.stderr.readline()                 # progress: the run is under way
        if not line and proc.poll() is not None:
            break
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err[-2000:]
    assert err.strip().splitlines()[-1] == "terminated (SIGTERM)"
    assert "Traceback" not in err
    assert not list(out.iterdir())                    # no output, no temporary


# -- 22.4, 22.5, 22.6, 22.11, 22.12, 22.13, 22.16: inputs refused in one line before the work --
def _one_error_line(capsys, words):
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1 and words in err, err


@pytest.mark.parametrize("argv, words", [
    (["simulate", "turn", "--radius", "0"], "radius must be in [3, 1000] m"),
    (["simulate", "constant-speed", "--set", "w=1e300"], "parameter w must be >= 0 and <= 10"),
    (["simulate", "constant-speed", "--set", "xH=1e300"], "parameter xH must be >= 0 and <= 10"),
    (["simulate", "constant-speed", "--set", "zH=1e300"], "parameter zH must be >= 0 and <= 10"),
    (["simulate", "constant-speed", "--set", "RF=1e300"], "parameter RF must be > 0 and <= 10"),
    (["simulate", "constant-speed", "--set", "RR=1e300"], "parameter RR must be > 0 and <= 10"),
    (["simulate", "constant-speed", "--set", "H=1e300"], "parameter H must be >= 0 and <= 10"),
    (["simulate", "constant-speed", "--set", "grav=1e300"],
     "parameter grav must be >= 0 and <= 100"),
    (["simulate", "constant-speed", "--set", "I8xx=0"], "breaks the triangle inequality"),
    (["simulate", "constant-speed", "--set", "m8=80", "--set", "m8=90"], "m8 is given twice"),
    (["simulate", "constant-speed", "--set", "lambda_=0.3", "--set", "lambda=0.2"],
     "lambda is given twice"),
    (["simulate", "--model", "benchmark-bicycle", "--max-steps", "-5"], "max_steps must be"),
    (["simulate", "--model", "benchmark-bicycle", "--min-step", "nan"], "min_step must be"),
    (["simulate", "--model", "benchmark-bicycle", "--liftoff-tolerance", "nan"],
     "liftoff_tolerance must be"),
    (["stability", "--speeds", "0:15:100000000", "--output", "s.npz"], "at most 2001"),
    (["stability", "--speeds", "1e308", "--output", "s.npz"], "in [0, 50] m/s"),
    (["control", "--speeds", "1:10:1000000", "--output", "c.npz"], "at most 2001"),
    (["simulate", "rider-roll", "--controller", "lqr", "--speed", "0"],
     "speed must be in [0.5, 50] m/s for the lqr controller, got 0 m/s"),
    (["simulate", "lane-change", "--speed", "0.2"], "speed must be in [0.5, 50] m/s"),
    (["simulate", "turn", "--speed", "0.49"], "speed must be in [0.5, 50] m/s"),
])
def test_bad_inputs_exit_2_with_one_line(argv, words, tmp_path, capsys, monkeypatch):
    from scooter.faces.cli import main
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--quiet"] if argv[0] == "simulate" else argv) == 2
    _one_error_line(capsys, words)
    assert not list(tmp_path.iterdir())


def test_control_default_speeds_parse_and_speeds_come_sorted():
    import argparse
    from scooter.analysis.stability import parse_speeds
    from scooter.faces import control_cli
    parser = argparse.ArgumentParser()
    control_cli.add_arguments(parser)
    default = parser.parse_args(["--output", "c.npz"]).speeds
    np.testing.assert_allclose(parse_speeds(default), np.arange(0.5, 15.01, 0.5), rtol=1e-12)
    np.testing.assert_array_equal(parse_speeds("0.0251,1.411,0,1e-9,1.411"),
                                  [0.0, 1e-9, 0.0251, 1.411])


@pytest.mark.parametrize("argv, words", [
    (["animate", "constant-speed", "--playback", "1e-6", "--output", "a.html"], "at most 2000"),
    (["animate", "constant-speed", "--playback", "0.01", "--output", "a.html"], "at most 2000"),
    (["bench", "--calls", "1000000000000"], "--calls must be in [1, 1000000]"),
])
def test_unbounded_work_is_refused_before_it_starts(argv, words, tmp_path, capsys, monkeypatch):
    from scooter.faces.cli import main
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    _one_error_line(capsys, words)
    assert not list(tmp_path.iterdir())


# -- 22.10: output names that only the temporary makes too long; an immutable output -----
def test_output_checks_see_the_temporary_name_and_a_file_that_cannot_be_replaced(tmp_path,
                                                                                 capsys):
    import os
    import subprocess
    from scooter.faces.cli import main
    name = "r" * (250 - len(".npz")) + ".npz"                  # 250 bytes: fits, its temporary not
    assert main(["simulate", "constant-speed", "--quiet", "--output",
                 str(tmp_path / name)]) == 2
    _one_error_line(capsys, "is too long")
    target = tmp_path / "locked.npz"
    target.write_bytes(b"old")
    if subprocess.run(["chattr", "+i", str(target)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not available here")
    try:
        assert main(["simulate", "constant-speed", "--quiet", "--output", str(target)]) == 2
        _one_error_line(capsys, "cannot be replaced")
    finally:
        subprocess.run(["chattr", "-i", str(target)], capture_output=True)
    assert target.read_bytes() == b"old" and sorted(os.listdir(tmp_path)) == ["locked.npz"]


# -- 22.17: Ctrl-C in a process-pool sweep stops at once ----------------------------------
def test_ctrl_c_in_a_process_pool_sweep_does_not_wait_for_the_running_tasks():
    import os
    import signal
    import time
    from scooter.analysis.sweeps import run_tasks
    timer = threading.Timer(2.0, os.kill, (os.getpid(), signal.SIGINT))   # Ctrl-C after 2 s
    # as a terminal's Ctrl-C, even when whoever started the suite ignores SIGINT (a shell's
    # background job does)
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    start = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_tasks(time.sleep, [(30.0,), (30.0,)], "processes", workers=2, progress=False)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, saved)
    assert time.monotonic() - start < 10.0                  # not the 30 s of a task


# -- 22.15: cache-fault messages say what is there ----------------------------------------
def test_a_dangling_link_as_cache_folder_is_called_one(tmp_path, monkeypatch, capsys):
    from scooter.toolkit import cache
    link = tmp_path / "cache"
    link.symlink_to(tmp_path / "gone")
    monkeypatch.setenv("SCOOTER_CACHE_DIR", str(link))
    cache._WARNED.clear()
    assert cache.store("derived", "f" * 64, {"x": 1}) is None
    assert cache.load("derived", "f" * 64) is None
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "broken symbolic link" in err[0], err
    assert not (tmp_path / "gone").exists()


# -- 22.13: the control summary names the speeds where the design cannot be trusted -------
def test_control_summary_warns_near_uncontrollable_speeds():
    from scooter.analysis.control.design import NEAR_UNCONTROLLABLE_GAIN, design
    result = design("scooter", np.array([0.02508, 1.0, 5.0]), "lqr")
    text = result.summary()
    assert "warning: nearly uncontrollable at 0.02508 m/s" in text, text
    assert np.nanmax(np.abs(result.gains[1:])) < 0.1 * NEAR_UNCONTROLLABLE_GAIN
    assert "1 m/s" not in text.split("warning")[1]


# -- 22.15: what stands in the way of the cache is named, never deleted, never "read-only" --
def _load_module_into(root, monkeypatch):
    """The numba backend's module step for the rolling disc with ``root`` as the cache folder:
    the backend (not yet compiled) and its stderr lines. The disc's module in this process
    (if any) is put back afterwards."""
    from scooter.backends import numba_backend as nb
    from scooter.models.catalog import get_model
    from scooter.toolkit import cache
    model = get_model("rolling-disc")
    monkeypatch.setenv("SCOOTER_CACHE_DIR", str(root))
    cache._WARNED.clear()
    be = object.__new__(nb.NumbaBackend)
    be._say = lambda msg: None
    be._native_wanted = nb.native_requested(None)
    be.opt = nb.kernel_opt()
    be._key = nb.module_key(model, be._native_wanted, be.opt)
    be.module_path = nb.generated_module_path(model, be._native_wanted, be.opt)
    saved = sys.modules.pop(be.module_path.stem, None)
    try:
        be._load_module(model)
    finally:
        sys.modules.pop(be.module_path.stem, None)
        if saved is not None:
            sys.modules[be.module_path.stem] = saved
    return be


def _stderr_lines(capsys):
    return capsys.readouterr().err.strip().splitlines()


def test_a_file_as_the_cache_folder_is_said_in_one_line(tmp_path, monkeypatch, capsys):
    """Before: "is a file, not a folder" and then "cannot write .../numba-.../...py (Not a
    directory)": two lines for one fault (and two again from ``cache info``)."""
    from scooter.faces.cli import main
    blocker = tmp_path / "a-file"
    blocker.write_text("mine")
    be = _load_module_into(blocker, monkeypatch)
    err = _stderr_lines(capsys)
    assert len(err) == 1 and "is a file, not a folder" in err[0], err
    assert be._cache_mode == "temporary" and blocker not in be.module_path.parents
    assert blocker.read_text() == "mine"
    for action in ("info", "clear"):
        assert main(["cache", action]) == 2
        err = _stderr_lines(capsys)
        assert err == [f"error: the cache path {blocker} is a file, not a folder"], err
    assert blocker.read_text() == "mine"


def _module_folder(root, monkeypatch):
    """A module folder of the disc in ``root``, as a run leaves it (the module written)."""
    be = _load_module_into(root, monkeypatch)
    assert be._cache_mode == "writable"
    return be.module_path.parent


def test_a_file_named_like_numbas_folder_is_named_not_called_read_only(tmp_path, monkeypatch,
                                                                      capsys):
    """Before: "... is read-only and its compiled code is incomplete", run after run."""
    from scooter.faces.cli import main
    root = tmp_path / "cache"
    folder = _module_folder(root, monkeypatch)
    junk = folder / "__pycache__"
    shutil.rmtree(junk, ignore_errors=True)              # (numba made it on the import)
    junk.write_text("not numba's")
    capsys.readouterr()
    for _ in range(2):                                    # the same words on the next run
        be = _load_module_into(root, monkeypatch)
        err = _stderr_lines(capsys)
        assert len(err) == 1 and f"{junk} is a file where scooter keeps its compiled code" in \
            err[0] and "remove it by hand" in err[0] and "nothing will be cached" in err[0], err
        assert "read-only" not in err[0]
        assert be._cache_mode == "temporary" and root not in be.module_path.parents
    assert main(["cache", "clear"]) == 1                  # scooter's files go, the junk stays
    out = capsys.readouterr().out
    assert f"could not remove {folder.name}: holds 1 entry scooter did not write (__pycache__)" \
        in out, out
    assert junk.read_text() == "not numba's" and sorted(os.listdir(folder)) == ["__pycache__"]


def test_a_folder_named_like_the_manifest_is_named_and_cache_clear_removes_it_if_empty(
        tmp_path, monkeypatch, capsys):
    """Before: the manifest could not be written, so every run discarded and recompiled its
    code (23 s) without a word, and ``cache clear`` could not remove the module folder."""
    from scooter.backends.compiled_cache import MANIFEST_NAME
    from scooter.faces.cli import main
    root = tmp_path / "cache"
    folder = _module_folder(root, monkeypatch)
    (folder / MANIFEST_NAME).mkdir()
    capsys.readouterr()
    be = _load_module_into(root, monkeypatch)
    err = _stderr_lines(capsys)
    assert len(err) == 1 and f"{folder / MANIFEST_NAME} is a folder where scooter records" in \
        err[0] and "python -m scooter cache clear" in err[0], err
    assert be._cache_mode == "temporary" and root not in be.module_path.parents
    assert main(["cache", "clear"]) == 0                  # empty: removing it loses nothing
    assert "removed" in capsys.readouterr().out and not folder.exists()
    assert _load_module_into(root, monkeypatch)._cache_mode == "writable"   # cached again
    assert _stderr_lines(capsys) == []
    # a manifest-named folder that holds something is not scooter's to remove
    (folder / MANIFEST_NAME).mkdir()
    (folder / MANIFEST_NAME / "notes.txt").write_text("mine")
    be = _load_module_into(root, monkeypatch)
    err = _stderr_lines(capsys)
    assert len(err) == 1 and "it is not empty" in err[0] and be._cache_mode == "temporary", err
    assert main(["cache", "clear"]) == 1
    assert f"holds 1 entry scooter did not write ({MANIFEST_NAME}/)" in capsys.readouterr().out
    assert (folder / MANIFEST_NAME / "notes.txt").read_text() == "mine"


def test_cache_clear_names_a_foreign_file_inside_numbas_folder(tmp_path, monkeypatch, capsys):
    """Before: "Directory not empty (2 entries left)", with no word of what was there."""
    from scooter.faces.cli import main
    root = tmp_path / "cache"
    folder = _module_folder(root, monkeypatch)
    (folder / "__pycache__").mkdir(exist_ok=True)
    (folder / "__pycache__" / "junk.txt").write_text("mine")
    capsys.readouterr()
    assert main(["cache", "clear"]) == 1
    out = capsys.readouterr().out
    assert "holds 1 entry scooter did not write (__pycache__/junk.txt): remove it by hand" in \
        out, out
    assert sorted(p.name for p in folder.rglob("*")) == ["__pycache__", "junk.txt"]


# -- 22.16: no LQR where steering cannot balance the scooter -------------------------------
def test_lqr_is_refused_below_its_speed_where_the_design_is_near_uncontrollable():
    """Before: at 0 m/s the LQR "balanced" the scooter by turning the handlebar 5.86 rad.
    The slowest speed allowed is where the design is still well conditioned: its gains stay
    far below the near-uncontrollable level, which they pass at standstill."""
    from scooter.analysis.control import make_controller
    from scooter.analysis.control.design import (LQR_MIN_SPEED, NEAR_UNCONTROLLABLE_GAIN,
                                                 design)
    from scooter.models.scenarios import get_scenario
    result = design("scooter", np.array([0.0, LQR_MIN_SPEED]), "lqr")
    at_rest, slowest = np.abs(result.gains).max(axis=(1, 2))
    assert at_rest > NEAR_UNCONTROLLABLE_GAIN            # N m/rad: steering hardly reaches roll
    assert slowest < 0.2 * NEAR_UNCONTROLLABLE_GAIN
    ok = make_controller("lqr", get_scenario("rider-roll", speed=LQR_MIN_SPEED))
    np.testing.assert_array_equal(ok.speeds, [LQR_MIN_SPEED])
    with pytest.raises(ValueError, match=r"speed must be in \[0.5, 50\] m/s"):
        make_controller("lqr", get_scenario("rider-roll", speed=0.999 * LQR_MIN_SPEED))
    # the roll-rate rule is not a design at a speed: it stays available
    assert make_controller("roll-rate", get_scenario("rider-roll", speed=0.0)) is not None
