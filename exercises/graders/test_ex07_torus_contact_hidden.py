"""Hidden grader for exercise 7: the rear wheel's dimensions, other states."""
import numpy as np
import pytest
from scipy.linalg import expm

from _grading import HIDDEN_HINT, array, close, exercise, pair, skew

pytestmark = pytest.mark.hidden
ex = exercise("ex07_torus_contact")
E = np.eye(3)
R, e = 0.096, 0.0192  # rear wheel: RR and eR = 0.2 RR


def torus(r, A, xi, eta):
    radial = np.array([np.cos(xi), 0.0, -np.sin(xi)])
    return r + A @ ((R + e * np.cos(eta)) * radial + e * np.sin(eta) * E[1])


@pytest.mark.points(1)
def test_rear_wheel():
    """Contact point, tangents and contact velocity for R = 0.096, e = 0.0192 at a random state."""
    rng = np.random.default_rng(107)
    r, A = rng.uniform(-1, 1, 3), expm(skew(rng.uniform(-1, 1, 3)))
    xi, eta = rng.uniform(0, 2 * np.pi, 2)
    h = 1e-6
    close(ex.contact_point(r, A, xi, eta, R, e), torus(r, A, xi, eta), "contact point of the rear wheel",
          atol=1e-12, hint=HIDDEN_HINT)
    tL, tT = pair(ex.tangents(A, xi, eta, R, e), "tangents(A, xi, eta, R, e)")
    close(array(tL, (3,), "tL"), (torus(r, A, xi + h, eta) - torus(r, A, xi - h, eta)) / (2 * h),
          "tL of the rear wheel", rtol=1e-6, atol=1e-9)
    close(array(tT, (3,), "tT"), (torus(r, A, xi, eta + h) - torus(r, A, xi, eta - h)) / (2 * h),
          "tT of the rear wheel", rtol=1e-6, atol=1e-9)
    rdot, w = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
    local = A.T @ (torus(r, A, xi, eta) - r)
    expected = rdot + A @ np.cross(w, local)
    close(ex.contact_velocity(rdot, A, w, xi, eta, R, e), expected, "contact velocity of the rear wheel",
          rtol=1e-8, atol=1e-10)
