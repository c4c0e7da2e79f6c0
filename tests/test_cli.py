"""The command line: `python -m scooter simulate ...`, exit codes and messages."""
import json
import subprocess
import sys

import numpy as np
import pytest

from scooter.faces.cli import main


@pytest.mark.parametrize("argv, words", [
    (["simulate", "flying"], "unknown scenario 'flying'"),
    (["simulate", "motor", "--backend", "abacus"], "unknown backend 'abacus'"),
    (["simulate", "motor", "--set", "wheels=3"], "unknown parameter 'wheels'"),
    (["simulate", "motor", "--set", "m8=-70"], "parameter m8 must be > 0"),
    (["simulate", "motor", "--set", "RF=0"], "parameter RF must be > 0"),
    (["simulate", "motor", "--set", "k4=abc"], "--set k4: 'abc' is not a number"),
    (["simulate", "motor", "--speed", "nan"], "--speed must be a finite number"),
    (["simulate", "motor", "--t-end", "-2"], "t_end must be in (0, 1000]"),
    (["simulate", "motor", "--output", "x.csv"], "--output must name a .npz file"),
    (["simulate", "motor", "--speed"], "expected one argument"),
    (["fly"], "invalid choice"),
    (["simulate", "motor", "--backend", "lambdify", "--set", "lambda=1.5", "--quiet"],
     "initial position problem has no physical solution"),
])
def test_bad_input_exits_2_with_one_line(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and words in err
    assert len(err.splitlines()) == 1


def test_simulate_writes_npz_and_summary(tmp_path):
    out = tmp_path / "brake.npz"
    proc = subprocess.run(
        [sys.executable, "-m", "scooter", "simulate", "brake", "--backend", "lambdify",
         "--t-end", "0.3", "--torque-slope", "3", "--set", "lambda=0.3", "--set", "m8=80",
         "--quiet", "--output", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "scenario brake" in proc.stdout and "completed without a fall" in proc.stdout
    data = np.load(out)
    meta = json.loads(str(data["meta"]))
    assert meta["settings"]["torque_slope"] == 3.0 and meta["settings"]["torque_sign"] == -1.0
    assert meta["parameters"]["lambda"] == 0.3 and meta["parameters"]["m8"] == 80.0
    assert meta["backend"] == "lambdify" and data["q"].shape[1] == 17
    assert data["t"][-1] == pytest.approx(0.3)


def test_a_fall_is_a_success(tmp_path, capsys):
    code = main(["simulate", "rider-roll", "--backend", "lambdify", "--amplitude", "0.5",
                 "--omega", "1", "--quiet"])
    assert code == 0
    assert "FELL at t = " in capsys.readouterr().out
