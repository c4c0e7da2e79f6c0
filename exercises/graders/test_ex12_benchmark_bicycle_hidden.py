"""Hidden grader for exercise 12: speeds the visible tests do not use."""
import numpy as np
import pytest
import scipy.linalg

from _grading import HIDDEN_HINT, close, exercise
from test_ex12_benchmark_bicycle import C1, K0, K2, M, eigs, g, ordered

pytestmark = pytest.mark.hidden
ex = exercise("ex12_benchmark_bicycle")


@pytest.mark.points(1)
def test_other_speeds():
    """The eigenvalues at 1.7, 4.6 and 9.3 m/s solve the generalised eigenproblem."""
    for v in (1.7, 4.6, 9.3):
        ref = scipy.linalg.eigvals(np.block([[np.zeros((2, 2)), np.eye(2)], [-(g * K0 + v**2 * K2), -v * C1]]),
                                   np.block([[np.eye(2), np.zeros((2, 2))], [np.zeros((2, 2)), M]]))
        close(ordered(eigs(v)), ordered(ref), f"the eigenvalues at v = {v} m/s", atol=1e-7,
              hint=HIDDEN_HINT)
