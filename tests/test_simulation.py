"""The five scenarios with the readable backend, against the thesis and against physics."""
import json
import math

import numpy as np
import pytest

from scooter.models.model import CONSTRAINTS, COORDINATES
from scooter.models.parameters import Parameters
from scooter.analysis.simulate import simulate

BACKEND = "lambdify"
WEIGHT = 87.25 * 9.81


@pytest.fixture(scope="module")
def constant_speed():
    return simulate("constant-speed", backend=BACKEND, progress=False)


def test_constant_speed_residuals_and_distance(constant_speed):
    r = constant_speed
    assert not r.fell and r.t[-1] == pytest.approx(10.0)
    assert np.abs(r.residual[:, :8]).max() < 1e-8
    assert np.abs(r.residual[:, 8:]).max() < 1e-6
    assert r["x2"][-1] == pytest.approx(50.0, abs=0.5)
    assert r["x2_d"][-1] == pytest.approx(5.0, abs=0.01)
    for name in ("phi2", "delta", "psi2"):
        assert np.abs(r[name]).max() < 1e-6, name
    # the thesis: z2 settles near 0.141 m
    assert r["z2"][-1] == pytest.approx(0.141, abs=1e-3)


def test_weight_is_carried_by_the_normal_multipliers(constant_speed):
    lam = constant_speed.lam[-1]
    # reactions are -D^T lambda: the ground pushes up with -lambda1 and -lambda2
    assert -(lam[0] + lam[1]) == pytest.approx(WEIGHT, rel=1e-3)
    front, rear = constant_speed.normal_forces[-1]
    assert front > 0 and rear > 0


def test_energy_is_conserved_without_damping_and_drive():
    params = Parameters(d4=0.0, d6=0.0)
    # undamped, the unloaded start makes the front wheel bounce off the ground: keep the
    # contact bilateral (as the thesis does) so that the run lasts the whole 2 s
    r = simulate("constant-speed", backend=BACKEND, params=params, t_end=2.0, rtol=1e-10,
                 atol=1e-12, liftoff_tolerance=math.inf, progress=False)
    assert not r.fell
    drift = np.abs(r.energy - r.energy[0]).max() / abs(r.energy[0])
    assert drift < 1e-7
    # and with the thesis' damping the energy decreases
    damped = simulate("constant-speed", backend=BACKEND, t_end=0.5, progress=False)
    assert damped.energy[-1] < damped.energy[0] - 1.0


def test_motor():
    r = simulate("motor", backend=BACKEND, progress=False)
    assert not r.fell
    assert r["x2"][-1] == pytest.approx(80.0, abs=2.0)
    assert r["x2_d"][-1] == pytest.approx(14.0, abs=0.5)


def test_brake():
    r = simulate("brake", backend=BACKEND, progress=False)
    assert not r.fell
    assert r["x2"][-1] == pytest.approx(35.0, abs=2.0)
    assert r["x2_d"][-1] == pytest.approx(0.5, abs=0.3)


def test_rider_roll_falls_earlier_for_the_larger_setting():
    gentle = simulate("rider-roll", backend=BACKEND, amplitude=0.05, omega=0.5, progress=False)
    strong = simulate("rider-roll", backend=BACKEND, amplitude=0.5, omega=1.0, progress=False)
    assert gentle.fell and strong.fell
    assert gentle.fell_at < 4.0 and strong.fell_at < 4.0
    assert strong.fell_at < gentle.fell_at
    assert gentle.t[-1] == pytest.approx(gentle.fell_at)
    assert gentle.meta["fell_at"] == gentle.fell_at and gentle.meta["fall_reason"]


def test_rider_pitch_follows_the_prescribed_motion():
    r = simulate("rider-pitch", backend=BACKEND, t_end=2.0, progress=False)
    expected = 0.2 * np.sin(2.0 * r.t)
    np.testing.assert_allclose(r["theta82"], expected, atol=1e-8)
    assert np.abs(r.residual[:, :8]).max() < 1e-8


def test_bilateral_contact_reproduces_the_thesis_run():
    """With math.inf the contact never counts as lost, as in the thesis' bilateral model."""
    lost = simulate("rider-pitch", backend=BACKEND, amplitude=0.3, omega=4.0, t_end=1.5,
                    progress=False)
    kept = simulate("rider-pitch", backend=BACKEND, amplitude=0.3, omega=4.0, t_end=1.5,
                    liftoff_tolerance=math.inf, progress=False)
    assert lost.fell and "front wheel left the ground" in lost.fall_reason
    assert not kept.fell and kept.t[-1] == pytest.approx(1.5)
    assert kept.normal_forces[:, 0].min() < -lost.meta["liftoff_tolerance_N"]


def test_result_arrays_and_npz(tmp_path):
    r = simulate("motor", backend=BACKEND, t_end=0.2, progress=False)
    N = len(r.t)
    path = tmp_path / "motor.npz"
    r.save_npz(path)
    data = np.load(path)
    shapes = {"t": (N,), "q": (N, 17), "qd": (N, 17), "lam": (N, 12), "residual": (N, 12),
              "energy": (N,), "r": (N, 7, 3), "contact": (N, 2, 3)}
    for key, shape in shapes.items():
        assert data[key].shape == shape, key
    assert list(data["coordinates"]) == list(COORDINATES)
    assert list(data["constraints"]) == list(CONSTRAINTS)
    meta = json.loads(str(data["meta"]))
    assert meta["scenario"] == "motor" and meta["backend"] == BACKEND
    assert meta["parameters"]["lambda"] == pytest.approx(math.pi / 10)
    assert meta["fell_at"] is None and meta["alpha"] == 50.0
    assert {"numpy", "scipy", "sympy", "scooter"} <= set(meta["versions"])
    # contact points lie on the ground and the CG of body 2 is x2, y2, z2
    np.testing.assert_allclose(data["contact"][:, :, 2], 0.0, atol=1e-9)
    np.testing.assert_allclose(data["r"][:, 0], data["q"][:, :3], atol=1e-12)


@pytest.mark.parametrize("kwargs, words", [
    (dict(scenario="flying"), "unknown scenario 'flying'"),
    (dict(backend="nope"), "unknown backend 'nope'"),
    (dict(t_end=-1.0), "t_end must be in (0, 1000]"),
    (dict(speed=float("nan")), "speed must be in [0, 50]"),
    (dict(alpha=-1.0), "alpha must be a finite number >= 0"),
    (dict(rtol=0.0), "rtol must be a finite number >= 2.22e-14"),
    (dict(params={"m8": -3}), "parameter m8 must be > 0"),
    (dict(method="Euler"), "unknown method 'Euler'"),
])
def test_bad_input_raises_clear_value_errors(kwargs, words):
    kwargs.setdefault("backend", BACKEND)
    with pytest.raises(ValueError) as err:
        simulate(**kwargs, progress=False)
    assert words in str(err.value)
