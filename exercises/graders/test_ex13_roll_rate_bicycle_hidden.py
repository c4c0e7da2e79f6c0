"""Hidden grader for exercise 13: another speed than the visible tests use."""
import numpy as np
import pytest

from _grading import HIDDEN_HINT, array, check, close, exercise
from test_ex13_roll_rate_bicycle import eigs, ordered, reference_eigenvalues, reference_threshold

pytestmark = pytest.mark.hidden
ex = exercise("ex13_roll_rate_bicycle")


@pytest.mark.points(1)
def test_other_speed():
    """At 2.2 m/s the eigenvalues and the smallest stabilising gain match the reference."""
    close(ordered(eigs(2.2, 33.3)), reference_eigenvalues(2.2, 33.3),
          "the closed-loop eigenvalues at v = 2.2 m/s, k = 33.3 N m s/rad", atol=1e-7, rtol=1e-8,
          hint=HIDDEN_HINT)
    k = float(array(ex.minimum_stabilising_gain(2.2, 300.0, 1e-7), (), "minimum_stabilising_gain(2.2)"))
    check(abs(k - reference_threshold(2.2, 300.0)) < 1e-5,
          f"minimum_stabilising_gain(2.2, 300.0, 1e-7) = {k:.8g} N m s/rad is not the threshold "
          f"{HIDDEN_HINT}")
