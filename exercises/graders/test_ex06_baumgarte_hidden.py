"""Hidden grader for exercise 6: other sizes and gains than the visible tests use."""
import numpy as np
import pytest

from _grading import HIDDEN_HINT, array, close, exercise, pair

pytestmark = pytest.mark.hidden
ex = exercise("ex06_baumgarte")


@pytest.mark.points(1)
def test_other_sizes():
    """gamma with one holonomic and three nonholonomic rows, all terms at once; a larger system."""
    rng = np.random.default_rng(106)
    mh, mn, alpha, beta = 1, 3, 7.5, 2.5
    Ddot_qd, Edot = rng.normal(size=mh + mn), rng.normal(size=mh + mn)
    Cdot, Bqd, C = rng.normal(size=mh), rng.normal(size=mn), rng.normal(size=mh)
    expected = -Ddot_qd - Edot - 2 * alpha * np.r_[Cdot, Bqd] - beta**2 * np.r_[C, np.zeros(mn)]
    close(ex.baumgarte_rhs(Ddot_qd, Edot, Cdot, Bqd, C, alpha, beta), expected,
          "gamma with mh = 1, mn = 3 and all terms non-zero", rtol=1e-10,
          hint=HIDDEN_HINT)
    n, m = 8, 3
    X = rng.normal(size=(n, n))
    M, D = X @ X.T + n * np.eye(n), rng.normal(size=(m, n))
    Q, gamma = rng.normal(size=n), rng.normal(size=m)
    qdd, lam = pair(ex.solve_augmented(M, D, Q, gamma), "solve_augmented(M, D, Q, gamma)")
    qdd, lam = array(qdd, (n,), "qdd"), array(lam, (m,), "lam")
    close(np.r_[M @ qdd + D.T @ lam, D @ qdd], np.r_[Q, gamma], "both block rows for n = 8, m = 3",
          atol=1e-9, reveal=True)
