"""Initial conditions (book chapter 7): the thesis' position and velocity problems."""
import numpy as np
import pytest

from scooter_fixtures import lambdify_backend, model, thesis_state  # noqa: F401
from scooter.models.initial import InitialConditionError, scooter_initial_state, solve_position
from scooter.models.model import COORDINATES
from scooter.models.parameters import Parameters
from scooter.models.scenarios import get_scenario

IDX = {c: i for i, c in enumerate(COORDINATES)}


def test_position_problem_reproduces_thesis(thesis_state):
    q0, _ = thesis_state
    assert round(q0[IDX["z2"]], 4) == 0.1464
    assert round(q0[IDX["theta2"]], 4) == -0.0592
    assert round(q0[IDX["xi5"]], 4) == 1.9441
    assert round(q0[IDX["xi7"]], 2) == 1.63
    assert q0[IDX["eta5"]] == pytest.approx(2 * np.pi, abs=1e-9)
    assert q0[IDX["eta7"]] == pytest.approx(2 * np.pi, abs=1e-9)
    for c in ("phi82", "theta82"):
        assert abs(q0[IDX[c]]) < 1e-12


def test_velocity_problem(thesis_state):
    _, qd0 = thesis_state
    p = Parameters()
    v = 5.0
    assert qd0[IDX["x2"]] == pytest.approx(v, rel=1e-12)
    assert qd0[IDX["theta76"]] == pytest.approx(v / (p.RR + p.eR), rel=1e-12)
    others = [c for c in COORDINATES if c not in ("x2", "theta76", "theta54", "xi5", "xi7")]
    assert np.abs(qd0[[IDX[c] for c in others]]).max() < 1e-10


def test_rider_pitch_initial_rate(lambdify_backend):
    sc = get_scenario("rider-pitch", amplitude=0.3, omega=4.0)
    _, qd0 = scooter_initial_state(lambdify_backend, Parameters(), sc.speed, sc.inputs(0.0))
    assert qd0[IDX["theta82"]] == pytest.approx(0.3 * 4.0, rel=1e-12)


def test_constraints_hold_at_the_initial_state(lambdify_backend, thesis_state):
    q0, qd0 = thesis_state
    res = lambdify_backend.residuals(0.0, q0, qd0, Parameters().vector(), np.zeros(8))
    assert np.abs(res).max() < 1e-12


class _Impossible:
    """A backend stand-in whose one constraint x^2 + 1 = 0 has no real root."""
    mh = 1
    n = 2

    def constraint_terms(self, t, q, qd, p, u):
        C = np.array([q[0] ** 2 + 1.0])
        D = np.array([[2 * q[0], 0.0]])
        return C, D, np.zeros(1), np.zeros(1), np.zeros(1)


def test_position_problem_that_cannot_be_solved_says_so():
    with pytest.raises(InitialConditionError, match="did not converge"):
        solve_position(_Impossible(), [0.3, 0.0], [0], None, None)
    with pytest.raises(InitialConditionError, match="NaN"):
        solve_position(_Impossible(), [np.nan, 0.0], [0], None, None)


def test_unphysical_solution_is_refused(lambdify_backend):
    """A near-horizontal steer axis makes Newton converge with the deck below the ground."""
    params = Parameters(**{"lambda": 1.5})
    with pytest.raises(InitialConditionError, match=r"deck \(body 2\) below the ground"):
        scooter_initial_state(lambdify_backend, params, 5.0, np.zeros(8))
