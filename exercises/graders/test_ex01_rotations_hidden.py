"""Hidden grader for exercise 1: other angles than the visible tests use."""
import numpy as np
import pytest
from scipy.linalg import expm

from _grading import HIDDEN_HINT, close, exercise, skew

pytestmark = pytest.mark.hidden
ex = exercise("ex01_rotations")
E = np.eye(3)


@pytest.mark.points(1)
def test_random_angles():
    """Rx, Ry, Rz and zyx at angles the visible tests do not use."""
    rng = np.random.default_rng(101)
    for angle in rng.uniform(-3, 3, 3):
        for k, name in enumerate(("Rx", "Ry", "Rz")):
            close(getattr(ex, name)(angle), expm(angle * skew(E[k])), f"{name}({angle:.4g})", atol=1e-10,
                  hint=HIDDEN_HINT)
    psi, theta, phi = rng.uniform(-3, 3, 3)
    expected = expm(psi * skew(E[2])) @ expm(theta * skew(E[1])) @ expm(phi * skew(E[0]))
    close(ex.zyx(psi, theta, phi), expected, f"zyx({psi:.4g}, {theta:.4g}, {phi:.4g})", atol=1e-10)
