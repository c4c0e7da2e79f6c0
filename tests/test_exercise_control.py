"""The data and the claim of course exercise 14 (chapter 11), checked against the package.

The graders of exercise 14 run in seconds and without the package (Gradescope), so they type the
scooter's lateral matrices in and grade the LQR on them. Here: those matrices are the package's
linearisation, and the solution's gain, run by the package's controller in the nonlinear
``rider-roll`` scenario on the numba backend, keeps the scooter up for 10 s (the nonlinear part
of the exercise, too slow and too heavy for a grader's time limit on a cold cache).
"""
import ast
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from scooter.analysis import control as ctl
from scooter.models.model import INPUTS
from scooter.models.scenarios import get_scenario
from scooter.analysis.simulate import simulate

from scooter_fixtures import model  # noqa: F401

EXERCISES = Path(__file__).resolve().parents[1] / "exercises"


def _typed_arrays(path, names):
    """The module-level ``NAME = np.array(...)`` literals of ``path``, evaluated."""
    out = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 \
                and getattr(node.targets[0], "id", None) in names:
            out[node.targets[0].id] = eval(compile(ast.Expression(node.value), str(path), "eval"),
                                           {"np": np})
    assert set(out) == set(names), f"{path.name}: missing {set(names) - set(out)}"
    return out


def _solution(name):
    spec = importlib.util.spec_from_file_location(f"_solution_{name}",
                                                  EXERCISES / "solutions" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def ex14():
    return _solution("ex14_scooter_lqr")


def test_typed_matrices_are_the_package_linearisation(ex14):
    graders = EXERCISES / "graders"
    visible = _typed_arrays(graders / "test_ex14_scooter_lqr.py", ("A_5", "B_5"))
    hidden = _typed_arrays(graders / "test_ex14_scooter_lqr_hidden.py", ("A_8",))
    for v, A, B in [(5.0, visible["A_5"], visible["B_5"]), (5.0, ex14.A_5, ex14.B_5),
                    (8.0, hidden["A_8"], visible["B_5"])]:
        ss = ctl.state_space("scooter", v)
        assert ss.states == ("phi2", "delta", "phi2_d", "delta_d")
        np.testing.assert_allclose(A, ss.A, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(B, ss.B, rtol=1e-9, atol=1e-12)
    # the exercise's weights are the package's defaults, so its gain is the book's rider
    np.testing.assert_array_equal(np.diag(ex14.Q_RIDER), ctl.LQR_WEIGHTS["scooter"]["Q"])
    assert ex14.R_RIDER[0, 0] == ctl.LQR_WEIGHTS["scooter"]["R"]


def test_exercise_13_threshold_is_the_package_reference():
    ex13 = _solution("ex13_roll_rate_bicycle")
    for v in (2.2, 3.0):
        (lo, hi), = ctl.stabilising_roll_rate_gains(speed=v, published=True)
        assert hi == 500.0
        assert abs(ex13.minimum_stabilising_gain(v) - lo) < 1e-5


@pytest.mark.parametrize("setting", [(0.05, 0.5), (0.5, 1.0)])
def test_exercise_14_gain_keeps_rider_roll_up(setting, model, ex14):
    A, w = setting
    K = np.asarray(ex14.rider_gain(), dtype=float)
    sc = get_scenario("rider-roll")
    ref = ctl.make_controller("lqr", sc)
    np.testing.assert_allclose(K, ref.gains, rtol=1e-6)
    mine = ctl.StateFeedback(ref.n_inputs, ref.input_index, ref.state_index, [sc.speed], K,
                             ref.torque_limit, ref.speed_index,
                             info={"controller": "exercise 14", "law": "T_delta = -K x"})
    r = simulate("rider-roll", model=model, backend="numba", controller=mine, amplitude=A,
                 omega=w, t_end=10.0, progress=False)
    assert not r.fell and r.t[-1] == pytest.approx(10.0)
    assert np.abs(r["phi2"]).max() < 0.3
    T = np.abs(r.u[:, INPUTS.index("T_delta")]).max()
    assert 0 < T <= ctl.DEFAULT_TORQUE_LIMIT + 1e-12
    print(f"rider-roll {setting}: peak |phi2| {np.abs(r['phi2']).max():.4f} rad, "
          f"peak |T_delta| {T:.3f} N m")
