"""Grader for exercise 6: the Baumgarte right-hand side and the augmented system."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from _grading import array, check, close, exercise, pair

ex = exercise("ex06_baumgarte")
ALPHA, BETA = 3.0, 4.0
MH, MN = 2, 1
Z = np.zeros(MH + MN)


def rhs(Ddot_qd=Z, Edot=Z, C=Z[:MH], Cdot=Z[:MH], Bqd=Z[:MN]):
    out = ex.baumgarte_rhs(np.array(Ddot_qd), np.array(Edot), np.array(Cdot), np.array(Bqd), np.array(C),
                           ALPHA, BETA)
    return array(out, (MH + MN,), "baumgarte_rhs(Ddot_qd, Edot, Cdot, Bqd, C, alpha, beta)")


@pytest.mark.points(1)
def test_shape():
    """gamma has one entry per constraint row, holonomic rows first."""
    rhs()


@pytest.mark.points(2)
def test_velocity_terms():
    """gamma contains -Ddot qd, -Edot and -2 alpha [Cdot; B qd]."""
    v = np.array([1.0, -2.0, 0.5])
    close(rhs(Ddot_qd=v), -v, "gamma when only Ddot qd is non-zero",
          hint="gamma is what remains of the differentiated constraints D qdd + Ddot qd + Edot = 0 "
               "once D qdd is alone on the left: mind the side each term ends up on")
    close(rhs(Edot=v), -v, "gamma when only Edot is non-zero",
          hint="Edot moves to the right-hand side like Ddot qd does")
    close(rhs(Cdot=v[:MH]), np.r_[-2 * ALPHA * v[:MH], 0.0], "gamma when only Cdot is non-zero",
          hint="the damping term of Baumgarte's equation acts on the velocity-level error of the "
               "holonomic rows; which rows of gamma are those, and with which factor?")
    close(rhs(Bqd=v[MH:]), np.r_[0.0, 0.0, -2 * ALPHA * v[MH:]], "gamma when only B qd is non-zero",
          hint="for a nonholonomic row the velocity-level error is B qd itself: it is damped like "
               "Cdot, in the rows after the holonomic ones")


@pytest.mark.points(2)
def test_position_term():
    """gamma contains -beta^2 [C; 0]: the nonholonomic rows get no beta^2 term."""
    c = np.array([0.1, -0.3])
    close(rhs(C=c), np.r_[-BETA**2 * c, 0.0], "gamma when only C is non-zero",
          hint="the stiffness term acts on a position-level error: only the holonomic rows have one")


@pytest.mark.points(2)
def test_solve_augmented():
    """The solution satisfies M qdd + D^T lam = Q and D qdd = gamma."""
    rng = np.random.default_rng(6)
    n, m = 5, 2
    X = rng.normal(size=(n, n))
    M = X @ X.T + n * np.eye(n)
    D = rng.normal(size=(m, n))
    Q, gamma = rng.normal(size=n), rng.normal(size=m)
    out = ex.solve_augmented(M, D, Q, gamma)
    qdd, lam = pair(out, "solve_augmented(M, D, Q, gamma)")
    qdd, lam = array(qdd, (n,), "qdd"), array(lam, (m,), "lam")
    close(M @ qdd + D.T @ lam, Q, "M qdd + D^T lam (first block row)", atol=1e-9, reveal=True,
          hint="assemble the whole square matrix of the statement and solve for qdd and lam together")
    close(D @ qdd, gamma, "D qdd (second block row)", atol=1e-9, reveal=True,
          hint="the constraint rows must hold too: check the lower block row of your matrix")


def pendulum(alpha, beta, t_end=4.0, l=1.0, g=9.81):
    """A point mass on a massless rod in Cartesian coordinates, started off its constraint."""
    def f(t, y):
        x, z, xd, zd = y
        C = np.array([x * x + z * z - l * l])
        D = np.array([[2 * x, 2 * z]])
        qd = np.array([xd, zd])
        gamma = ex.baumgarte_rhs(np.array([2 * (xd * xd + zd * zd)]), np.zeros(1), D @ qd, np.zeros(0), C,
                                 alpha, beta)
        qdd, _ = ex.solve_augmented(np.eye(2), D, np.array([0.0, -g]), gamma)
        return [xd, zd, *qdd]
    y0 = [1.05 * np.sin(0.5), -1.05 * np.cos(0.5), 0.2, 0.0]  # 5 % too long, and moving off it
    sol = solve_ivp(f, (0, t_end), y0, rtol=1e-8, atol=1e-10)
    x, z = sol.y[0], sol.y[1]
    return sol, x * x + z * z - l * l


@pytest.mark.points(2)
def test_pendulum_returns_to_constraint():
    """A Cartesian pendulum started 5 % off its constraint returns to it with Baumgarte terms."""
    sol, residual = pendulum(ALPHA, BETA)
    check(sol.success, f"the pendulum integration failed: {sol.message}")
    check(abs(residual[-1]) < 1e-3 * abs(residual[0]),
          f"with alpha = {ALPHA}, beta = {BETA} the constraint error should decay, but it went from "
          f"{residual[0]:.3g} to {residual[-1]:.3g}: check the signs of the Baumgarte terms")
    _, free = pendulum(0.0, 0.0)
    check(abs(free[-1]) > 0.05, "without Baumgarte terms the error should stay (sanity check of gamma)")
