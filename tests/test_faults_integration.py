"""Issue 12.7 and 12.8: integration guards, implicit methods, non-physical states as falls.

Before, ``--rtol 1e-300 --atol 1e-300`` looped forever (lambdify) or blamed
"non-finite accelerations" (numba); ``--set k4=1e12`` crawled for minutes; and
``--set k4=0`` ended "completed without a fall" with the deck 0.41 m below the
ground.
"""
import math
import time

import numpy as np
import pytest

from scooter.faces.cli import main
from scooter.analysis.simulate import DEFAULT_MAX_STEPS, MIN_RTOL, simulate
from scooter_fixtures import model  # noqa: F401 (shared fixture)

STIFF = {"k4": 1e12}


@pytest.mark.parametrize("argv, words", [
    (["--rtol", "1e-300", "--atol", "1e-300"], "rtol must be a finite number >= 2.22e-14"),
    (["--atol", "1e-300"], "atol must be a finite number >= 1e-15"),
    (["--max-steps", "0"], "--max-steps must be at least 1"),
    (["--min-step", "-1"], "--min-step must be a finite number > 0"),
    (["--integrator", "Euler"], "unknown integrator 'Euler'"),
])
def test_tolerances_double_precision_cannot_meet_exit_2(argv, words, capsys):
    t0 = time.perf_counter()
    assert main(["simulate", "motor", "--quiet", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err
    assert time.perf_counter() - t0 < 20                 # refused, not run
    assert MIN_RTOL == pytest.approx(2.22e-14, rel=1e-3)


@pytest.mark.parametrize("backend, integrator", [("numba", "auto"), ("numba", "scipy"),
                                                 ("lambdify", "scipy")])
def test_step_budget_stops_a_stiff_run_with_the_reason(backend, integrator, model):  # noqa: F811
    budget = 150 if backend == "lambdify" else 2000
    t0 = time.perf_counter()
    r = simulate("constant-speed", backend=backend, integrator=integrator, model=model,
                 params=STIFF, t_end=0.5, max_steps=budget, progress=False)
    assert time.perf_counter() - t0 < 120
    assert r.fell and r.meta["n_steps"] == budget
    assert "step budget of" in r.fall_reason
    assert "too stiff for the explicit integrator: try --integrator Radau" in r.fall_reason
    assert r.t[-1] == pytest.approx(r.fell_at) and r.fell_at < 0.05
    assert DEFAULT_MAX_STEPS >= 10 * 2845                # the longest thesis run, 10 s


@pytest.mark.parametrize("integrator", ["auto", "scipy"])
def test_minimum_step_size_stops_the_run(integrator, model):  # noqa: F811
    r = simulate("constant-speed", backend="numba", integrator=integrator, model=model,
                 params=STIFF, t_end=0.5, min_step=1e-4, progress=False)
    assert r.fell and "step size fell below the minimum 0.0001 s" in r.fall_reason
    assert "too stiff for the explicit integrator" in r.fall_reason
    assert r.meta["n_steps"] < 50


def test_implicit_radau_integrates_stiff_suspensions(model):  # noqa: F811
    """k4 = 1e12: explicit RK45 is stopped (stability-limited); Radau runs in ~100 steps.

    (With Radau's loose tolerances RK45 goes unstable instead: a false lift-off.)
    At k4 = 1e8 Radau and the compiled explicit integrator agree.
    """
    kw = dict(model=model, t_end=0.5, rtol=1e-6, atol=1e-5, progress=False)
    explicit = simulate("constant-speed", params=STIFF, max_steps=3000, model=model,
                        t_end=0.5, progress=False)
    assert explicit.fell and "too stiff" in explicit.fall_reason
    radau = simulate("constant-speed", params=STIFF, method="Radau", **kw)
    assert not radau.fell and radau.meta["n_steps"] < 300
    assert abs(radau["s43"]).max() < 1e-6                # a rigid fork barely moves
    weight = radau.params.total_mass * radau.params.grav
    assert radau.normal_forces[-1].sum() == pytest.approx(weight, rel=0.1)
    soft = dict(kw, params={"k4": 1e8}, t_end=1.0)
    a = simulate("constant-speed", method="Radau", **soft)
    b = simulate("constant-speed", **soft)
    assert not a.fell and not b.fell
    np.testing.assert_allclose(a.q[-1, :3], b.q[-1, :3], atol=1e-4)
    # RK45 keeps the fork's lightly damped 1.1 kHz ringing (zeta about 0.01), which Radau damps:
    # the loads agree on average
    late = a.t > 0.5
    np.testing.assert_allclose(a.normal_forces[late].mean(axis=0),
                               b.normal_forces[late].mean(axis=0), rtol=0.02)


def test_cli_integrator_option(capsys):
    assert main(["simulate", "constant-speed", "--set", "k4=1e12", "--t-end", "0.2",
                 "--integrator", "Radau", "--rtol", "1e-6", "--atol", "1e-5", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "completed without a fall" in out


# -- 12.8: non-physical states are falls ---------------------------------------------------
def test_no_front_spring_is_a_fall_not_a_success(model):  # noqa: F811
    """k4 = 0: the fork collapses; before, the run 'completed' with the deck underground."""
    r = simulate("constant-speed", params={"k4": 0.0}, model=model, progress=False)
    assert r.fell and r.fell_at < 0.5
    assert r.fall_reason.startswith("the front suspension went beyond its travel (s43 = -0.05")
    assert r.t[-1] == r.fell_at and r.q.shape[0] == r.t.size == r.lam.shape[0]
    assert abs(r["s43"][:-1]).max() <= 0.05 and r.r[:, :, 2].min() > 0
    # the thesis scenarios stay well inside the travel
    ok = simulate("rider-pitch", model=model, progress=False)
    assert not ok.fell and abs(ok["s43"]).max() < 0.2 * 0.05
    assert ok["theta62"].max() < 0.5 * 0.35


def test_bodies_below_the_ground_are_detected():
    from scooter.models.model import BODIES, COORDINATES
    from scooter.analysis.simulate import nonphysical_state
    T = np.linspace(0, 0.1, 11)
    q = np.zeros((11, len(COORDINATES)))
    r = np.ones((11, len(BODIES), 3))
    assert nonphysical_state(T, q, r) is None
    r[7:, BODIES.index("2"), 2] = -0.01               # the deck goes under at sample 7
    r[9:, BODIES.index("8"), 2] = -0.2                # the rider later
    k, reason = nonphysical_state(T, q, r)
    assert k == 7 and reason.startswith("the deck passed through the ground")
    q[4, COORDINATES.index("theta62")] = 0.4          # the rear arm earlier still
    k, reason = nonphysical_state(T, q, r)
    assert k == 4 and "rear suspension went beyond its travel" in reason
    assert not math.isnan(T[k])
