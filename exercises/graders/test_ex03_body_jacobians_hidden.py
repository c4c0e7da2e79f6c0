"""Hidden grader for exercise 3: other configurations and dimensions than the visible tests use."""
import numpy as np
import pytest

from _grading import close, exercise, fd_jacobian
from test_ex03_body_jacobians import G_reference, r8

pytestmark = pytest.mark.hidden
ex = exercise("ex03_body_jacobians")


@pytest.mark.points(1)
def test_random_configuration():
    """H_rider (with other L, H) and G_rider at a random configuration."""
    rng = np.random.default_rng(103)
    q = np.r_[rng.uniform(-2, 2, 3), rng.uniform(-1.4, 1.4, 5)]
    L, H = 0.35, 1.3
    close(ex.H_rider(q, L, H), fd_jacobian(lambda x: r8(x, L, H), q), "H_rider at a random configuration",
          rtol=1e-6, atol=1e-7)
    close(ex.G_rider(q), G_reference(q), "G_rider at a random configuration", rtol=1e-5, atol=1e-6)
