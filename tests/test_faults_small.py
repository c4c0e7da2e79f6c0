"""Issue 12.9: the smaller faults, each reproduced.

Before: ``stability --set k4=0`` ended in a RuntimeError traceback; ``--t-end
1e-3`` complained about ``dt_out`` (not an option); ``--speeds 0:inf:3`` and
``alpha = beta = 1e200`` printed numpy RuntimeWarnings first; ``meta`` in the
``.npz`` held ``NaN``/``Infinity`` (not JSON); ``Parameters(m8=True)`` was a
1 kg rider while ``np.float32`` tolerances were refused; Ctrl-C printed a
KeyboardInterrupt traceback.
"""
import json
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from scooter.faces.cli import main
from scooter.models.parameters import Parameters
from scooter.analysis.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]


def _one_line(capsys, words):
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1 and words in err, err


def test_stability_without_front_spring_exits_2(tmp_path, capsys):
    assert main(["stability", "--set", "k4=0", "--speeds", "5", "--quiet",
                 "--output", str(tmp_path / "s.npz")]) == 2
    _one_line(capsys, "did not converge")
    assert not list(tmp_path.iterdir())


def test_short_runs_choose_their_output_step(capsys):
    assert main(["simulate", "constant-speed", "--t-end", "1e-3", "--quiet"]) == 0
    assert "simulated 0.001 s of 0.001 s" in capsys.readouterr().out
    r = simulate("constant-speed", t_end=1e-3, progress=False)
    assert r.t.size == 11 and r.meta["dt_out"] == pytest.approx(1e-4)


@pytest.mark.parametrize("argv, words", [
    (["stability", "--speeds", "0:inf:3", "--output", "x.npz"], "--speeds expects"),
    (["simulate", "motor", "--alpha", "1e200", "--beta", "1e200"],
     "alpha must be a finite number >= 0 and <= 1e+06"),
])
def test_no_numpy_warnings_before_the_message(argv, words, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # a RuntimeWarning would fail here
        assert main([*argv, "--quiet"]) == 2
    _one_line(capsys, words)


def _strict(text):
    def refuse(name):
        raise ValueError(f"{name} is not JSON")
    return json.loads(text, parse_constant=refuse)


def test_meta_is_strict_json(tmp_path):
    r = simulate("constant-speed", t_end=0.05, liftoff_tolerance=float("inf"), progress=False)
    r.meta["min_normal_force_N"][0] = float("nan")     # as after a singular sample
    path = r.save_npz(tmp_path / "r.npz")
    meta = _strict(str(np.load(path)["meta"]))
    assert meta["liftoff_tolerance_N"] == "inf" and meta["min_normal_force_N"][0] is None


def test_numbers_are_checked_by_kind_not_by_python_type():
    with pytest.raises(ValueError, match="parameter m8 must be a number .*got True"):
        Parameters(m8=True)
    with pytest.raises(ValueError, match="parameter m8 must be a number"):
        Parameters(m8=np.bool_(True))
    assert Parameters(m8=np.float32(70.5)).m8 == 70.5
    assert Parameters(k4=np.int64(100_000)).k4 == 1e5
    r = simulate("constant-speed", t_end=0.02, rtol=np.float32(1e-6), atol=np.float64(1e-8),
                 progress=False)
    assert not r.fell
    with pytest.raises(ValueError, match="rtol must be a finite number"):
        simulate("constant-speed", t_end=0.02, rtol=True, progress=False)


def _sigint_default():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_ctrl_c_prints_one_line_exits_130_and_leaves_no_file(tmp_path):
    out = tmp_path / "run.npz"
    cmd = [sys.executable, "-m", "scooter", "simulate", "motor", "--backend", "lambdify",
           "--output", str(out)]
    # a terminal's Ctrl-C reaches a process that handles SIGINT, even when whoever started
    # this suite ignores it (a shell's background job does): the child starts with the default
    proc = subprocess.Popen(cmd, cwd=ROOT, stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, preexec_fn=_sigint_default)
    deadline = time.monotonic() + 300
    line = ""
    while "[simulate motor] t =" not in line and time.monotonic() < deadline:
        line = proc.stderr.readline()               # progress: the run has started
        if not line and proc.poll() is not None:
            break
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    assert err.strip().splitlines()[-1] == "interrupted (Ctrl-C)"
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    assert not list(tmp_path.iterdir())
