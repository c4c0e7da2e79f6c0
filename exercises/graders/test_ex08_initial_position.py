"""Grader for exercise 8: the initial position problem of a four-bar linkage."""
import numpy as np
import pytest

from _grading import array, check, close, exercise, fd_jacobian, pair

ex = exercise("ex08_initial_position")
a, b, c, d = 0.10, 0.30, 0.25, 0.30  # crank-rocker (Grashof)
P = (a, b, c, d)


def assembled(theta2, branch):
    """Both assemblies by circle intersection (independent of Newton): q = (t2, t3, t4)."""
    A = a * np.array([np.cos(theta2), np.sin(theta2)])
    O4 = np.array([d, 0.0])
    delta = O4 - A
    dist = np.linalg.norm(delta)
    along = (b**2 - c**2 + dist**2) / (2 * dist)
    across = np.sqrt(b**2 - along**2)
    u = delta / dist
    B = A + along * u + branch * across * np.array([-u[1], u[0]])
    t3 = np.arctan2(*(B - A)[::-1])
    t4 = np.arctan2(*(B - O4)[::-1])
    return np.array([theta2, t3, t4])


def wrap(angle):
    return (angle + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.points(1)
def test_constraints_vanish_when_assembled():
    """C(q) = 0 at both assemblies of the linkage and C(q) != 0 when the loop is open."""
    for theta2 in (0.3, 2.0, -1.4):
        for branch in (1, -1):
            q = assembled(theta2, branch)
            close(ex.constraints(q, *P), [0.0, 0.0], f"C at an assembled configuration (theta2 = {theta2})",
                  atol=1e-12, reveal=True, hint="C = a e(theta2) + b e(theta3) - c e(theta4) - (d, 0)")
    C = array(ex.constraints(assembled(0.3, 1) + [0, 0.2, 0], *P), (2,), "C(q)")
    check(np.linalg.norm(C) > 1e-3, "C must not vanish when the coupler is turned away from the assembly")


@pytest.mark.points(2)
def test_jacobian_by_finite_differences():
    """jacobian(q) equals the finite-difference Jacobian of constraints(q)."""
    for q in ([0.3, 0.5, 1.4], [2.0, -0.4, 2.2]):
        q = np.array(q)
        J = array(ex.jacobian(q, *P), (2, 3), "jacobian(q)")
        expected = fd_jacobian(lambda x: np.asarray(ex.constraints(x, *P), dtype=float), q)
        close(J, expected, f"C_q at q = {q}", rtol=1e-6, atol=1e-8,
              hint="entry (i, j) is d C_i / d q_j; d cos(t)/dt = -sin(t)")


@pytest.mark.points(2)
def test_newton_converges_quadratically():
    """newton_raphson solves test systems in a few iterations (quadratic convergence)."""
    out = ex.newton_raphson(lambda x: np.array([x[0] ** 2 - 2.0]), lambda x: np.array([[2 * x[0]]]),
                            np.array([1.0]))
    x, iterations = pair(out, "newton_raphson(f, jac, x0)")
    close(x, [np.sqrt(2.0)], "solution of x^2 = 2 from x0 = 1", atol=1e-10)
    check(int(iterations) <= 8, f"Newton-Raphson should converge in about 5 iterations here, it took {iterations}")

    def f(x):
        return np.array([x[0] ** 2 + x[1] ** 2 - 4.0, x[0] - x[1]])

    def jac(x):
        return np.array([[2 * x[0], 2 * x[1]], [1.0, -1.0]])
    x, iterations = pair(ex.newton_raphson(f, jac, np.array([1.0, 0.5])), "newton_raphson(f, jac, x0)")
    close(x, [np.sqrt(2.0)] * 2, "solution of x^2 + y^2 = 4, x = y", atol=1e-10)
    check(int(iterations) <= 10, f"the 2-D test system should converge in under 10 iterations, took {iterations}")


@pytest.mark.points(1)
def test_newton_gives_up():
    """newton_raphson raises RuntimeError on x^2 + 1 = 0 (no real root) instead of looping forever."""
    try:
        ex.newton_raphson(lambda x: np.array([x[0] ** 2 + 1.0]), lambda x: np.array([[2 * x[0]]]),
                          np.array([0.5]), 1e-10, 30)
    except NotImplementedError:  # a subclass of RuntimeError: the stub must not score
        raise
    except RuntimeError:
        return
    raise AssertionError("x^2 + 1 = 0 has no real solution: after maxiter steps newton_raphson must "
                         "raise RuntimeError, but it returned")


@pytest.mark.points(2)
def test_solve_position_assembles():
    """solve_position keeps theta2 and returns an assembled linkage (coupler length b)."""
    for theta2 in (0.3, 2.0, 4.0):
        guess = assembled(theta2, 1)[1:] + [0.15, -0.1]
        q = array(ex.solve_position(theta2, guess, *P), (3,), "solve_position(theta2, guess, ...)")
        close(q[0], theta2, "q[0] (the independent coordinate)", atol=1e-14, hint="theta2 is given, not solved")
        A = a * np.array([np.cos(q[0]), np.sin(q[0])])
        B = np.array([d, 0.0]) + c * np.array([np.cos(q[2]), np.sin(q[2])])
        close(np.linalg.norm(B - A), b, f"coupler length at theta2 = {theta2}", atol=1e-9,
              hint="the loop does not close: check the Newton update and its stopping test")


@pytest.mark.points(1)
def test_solve_position_keeps_branch():
    """The guess chooses the assembly: each branch is found from a guess near it."""
    for branch in (1, -1):
        ref = assembled(1.0, branch)
        q = array(ex.solve_position(1.0, ref[1:] + 0.1, *P), (3,), "solve_position")
        close(wrap(q - ref), np.zeros(3), f"solution from a guess near branch {branch:+d}", atol=1e-8,
              hint="Newton-Raphson should converge to the assembly closest to the guess")
