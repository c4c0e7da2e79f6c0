"""Hidden grader for exercise 8: another four-bar linkage."""
import numpy as np
import pytest

from _grading import HIDDEN_HINT, array, close, exercise

pytestmark = pytest.mark.hidden
ex = exercise("ex08_initial_position")
P = (0.12, 0.40, 0.30, 0.35)  # another crank-rocker (Grashof)


@pytest.mark.points(1)
def test_other_linkage():
    """solve_position closes another linkage (other lengths, other crank angles)."""
    a, b, c, d = P
    for theta2 in (0.8, 3.5):
        q = array(ex.solve_position(theta2, np.array([0.6, 1.6]), *P), (3,), "solve_position")
        A = a * np.array([np.cos(q[0]), np.sin(q[0])])
        B = np.array([d, 0.0]) + c * np.array([np.cos(q[2]), np.sin(q[2])])
        close(q[0], theta2, "q[0] (the independent coordinate)", atol=1e-14)
        close(np.linalg.norm(B - A), b, f"coupler length of another linkage at theta2 = {theta2}", atol=1e-9,
              hint=HIDDEN_HINT)
        close(ex.constraints(q, *P), [0.0, 0.0], "C at your solution", atol=1e-9, reveal=True)
