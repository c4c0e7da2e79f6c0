r"""Exercise 8: the initial position problem of a four-bar linkage (chapter 7, initial conditions).

Before a simulation starts, the coordinates must satisfy the holonomic constraints. One fixes the
independent coordinates and solves :math:`C(q) = 0` for the dependent ones by Newton-Raphson, as
the scooter does for :math:`z_2, \theta_2, \phi_{82}, \theta_{82}, \xi_5, \xi_7, \eta_5, \eta_7`.
Here the mechanism is a four-bar linkage: ground pivots at :math:`O_2 = (0, 0)` and
:math:`O_4 = (d, 0)`, crank :math:`a` at angle :math:`\theta_2`, coupler :math:`b` at
:math:`\theta_3`, rocker :math:`c` at :math:`\theta_4` (angles from the x axis, rad; lengths m).
With :math:`q = (\theta_2, \theta_3, \theta_4)` the loop closure is

.. math::

   C(q) = \begin{bmatrix} a\cos\theta_2 + b\cos\theta_3 - c\cos\theta_4 - d \\
                          a\sin\theta_2 + b\sin\theta_3 - c\sin\theta_4 \end{bmatrix} = 0

and Newton-Raphson on the dependent coordinates :math:`q_d = (\theta_3, \theta_4)` iterates
:math:`C_{q_d}\,\Delta q_d = -C`, :math:`q_d \leftarrow q_d + \Delta q_d`.

Tasks
-----
1. ``constraints(q, a, b, c, d)``: :math:`C(q)`, shape (2,).
2. ``jacobian(q, a, b, c, d)``: :math:`C_q = \partial C/\partial q`, shape (2, 3).
3. ``newton_raphson(fun, jac, x0, tol=1e-10, maxiter=50)``: solve the square system
   ``fun(x) = 0`` from ``x0``; stop when the norm of the step is below ``tol`` and return
   ``(x, iterations)``; raise ``RuntimeError`` if it has not converged after ``maxiter`` steps
   (an endless loop would hang the simulation, and the grader).
4. ``solve_position(theta2, guess, a, b, c, d)``: the assembled :math:`q` (shape (3,)) with
   :math:`q_0 = \theta_2`, found with your Newton-Raphson from ``guess = (theta3, theta4)``.
   Of the two ways to assemble the linkage, the guess picks one.

What the graders check: the constraint vanishes exactly at assembled configurations; the Jacobian
against finite differences; quadratic convergence and giving up on a system without a solution;
that the solved linkage keeps the coupler length and stays on the branch of the guess.
"""
import numpy as np

__all__ = ["constraints", "jacobian", "newton_raphson", "solve_position"]


def constraints(q, a, b, c, d):
    """Loop-closure constraints C(q), shape (2,)."""
    # BEGIN SOLUTION
    # HINT: the two components of a e(theta2) + b e(theta3) - c e(theta4) - (d, 0), e(t) = (cos t, sin t).
    t2, t3, t4 = q
    return np.array([a * np.cos(t2) + b * np.cos(t3) - c * np.cos(t4) - d,
                     a * np.sin(t2) + b * np.sin(t3) - c * np.sin(t4)])
    # END SOLUTION


def jacobian(q, a, b, c, d):
    """C_q, shape (2, 3)."""
    # BEGIN SOLUTION
    # HINT: differentiate each row of C with respect to theta2, theta3, theta4.
    t2, t3, t4 = q
    return np.array([[-a * np.sin(t2), -b * np.sin(t3), c * np.sin(t4)],
                     [a * np.cos(t2), b * np.cos(t3), -c * np.cos(t4)]])
    # END SOLUTION


def newton_raphson(fun, jac, x0, tol=1e-10, maxiter=50):
    """Solve fun(x) = 0 from x0; return (x, iterations); RuntimeError after maxiter steps."""
    # BEGIN SOLUTION
    # HINT: in a for loop of at most maxiter steps solve jac(x) dx = -fun(x) (np.linalg.solve),
    # HINT: update x, return when the norm of dx is below tol; after the loop raise RuntimeError.
    x = np.array(x0, dtype=float)
    for iteration in range(1, maxiter + 1):
        try:
            dx = np.linalg.solve(np.atleast_2d(jac(x)), -np.atleast_1d(fun(x)))
        except np.linalg.LinAlgError as exc:
            raise RuntimeError(f"singular Jacobian at x = {x}") from exc
        x = x + dx
        if np.linalg.norm(dx) < tol:
            return x, iteration
    raise RuntimeError(f"Newton-Raphson did not converge in {maxiter} iterations")
    # END SOLUTION


def solve_position(theta2, guess, a, b, c, d):
    """Assembled q = (theta2, theta3, theta4) from the guess (theta3, theta4), shape (3,)."""
    # BEGIN SOLUTION
    # HINT: theta2 is fixed: let your Newton-Raphson solve for the other two angles only; their
    # HINT: Jacobian is part of the full one.
    def fun(qd):
        return constraints([theta2, *qd], a, b, c, d)

    def jac(qd):
        return jacobian([theta2, *qd], a, b, c, d)[:, 1:]
    qd, _ = newton_raphson(fun, jac, guess)
    return np.array([theta2, *qd])
    # END SOLUTION
