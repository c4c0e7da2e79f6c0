r"""Exercise 3: the Jacobians H and G of a body (chapter 3, Newton-Euler equations).

The rider (body 8) stands on the platform (body 2). With the first eight scooter coordinates

.. math::

   q = (x_2, y_2, z_2, \psi_2, \theta_2, \phi_2, \phi_{82}, \theta_{82})

its rotation and the position of its centre of gravity are

.. math::

   A_2 = R_z(\psi_2) R_y(\theta_2) R_x(\phi_2), \qquad A_8 = A_2 R_x(\phi_{82}) R_y(\theta_{82}),

   r_8 = r_2 + A_2 (-L, 0, 0) + A_8 (0, 0, H), \qquad r_2 = (x_2, y_2, z_2)

with :math:`L = 0.2` m and :math:`H = 1` m. The velocity of the centre of gravity and the local
angular velocity are linear in the speeds:

.. math::

   \dot r_8 = H_8(q)\,\dot q, \qquad \omega_8 = G_8(q)\,\dot q,
   \qquad H_8 = \partial r_8 / \partial q, \qquad G_8 = \partial \omega_8 / \partial \dot q .

Column :math:`j` of :math:`G_8` is the vector of the skew matrix
:math:`A_8^T\,\partial A_8/\partial q_j` (see exercise 2).

Tasks
-----
1. ``H_rider(q, L=0.2, H=1.0)``: the (3, 8) matrix :math:`H_8` (m/m and m/rad).
2. ``G_rider(q)``: the (3, 8) matrix :math:`G_8` (rad/m and rad/rad; the first three columns are 0).

``rider_rotation(q)`` and ``rider_position(q, L, H)`` are given. You may derive the Jacobians by
hand, or symbolically with sympy (``sympy.Matrix.jacobian``, then ``sympy.lambdify``) as the
``scooter`` package does.

What the graders check: shapes, the translation columns, and both matrices against finite
differences of the rider's position and rotation at random configurations.
"""
from functools import lru_cache

import numpy as np
import sympy as sp

__all__ = ["rider_rotation", "rider_position", "H_rider", "G_rider"]


def Rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rider_rotation(q):
    """A8 = Rz(psi2) Ry(theta2) Rx(phi2) Rx(phi82) Ry(theta82), (3, 3)."""
    x2, y2, z2, psi2, theta2, phi2, phi82, theta82 = q
    return Rz(psi2) @ Ry(theta2) @ Rx(phi2) @ Rx(phi82) @ Ry(theta82)


def rider_position(q, L=0.2, H=1.0):
    """r8 = r2 + A2 (-L, 0, 0) + A8 (0, 0, H) in m, shape (3,)."""
    x2, y2, z2, psi2, theta2, phi2, phi82, theta82 = q
    A2 = Rz(psi2) @ Ry(theta2) @ Rx(phi2)
    return np.array([x2, y2, z2]) + A2 @ [-L, 0.0, 0.0] + rider_rotation(q) @ [0.0, 0.0, H]


def H_rider(q, L=0.2, H=1.0):
    """H8 = d r8 / d q, shape (3, 8)."""
    # BEGIN SOLUTION
    # HINT: write r8 with sympy symbols, take sympy.Matrix.jacobian with respect to q, lambdify it;
    # HINT: or differentiate by hand (the first three columns are the identity).
    H_fun, _ = _derived()
    return np.array(H_fun(*q, L, H), dtype=float)
    # END SOLUTION


def G_rider(q):
    """G8 = d w8_local / d qdot, shape (3, 8)."""
    # BEGIN SOLUTION
    # HINT: column j is vee(A8^T dA8/dq_j), with vee(W) = (W[2, 1], W[0, 2], W[1, 0]).
    _, G_fun = _derived()
    return np.array(G_fun(*q), dtype=float)
    # END SOLUTION


# BEGIN SOLUTION
@lru_cache(maxsize=1)
def _derived():
    """Lambdified H8(q, L, H) and G8(q), derived once with sympy."""
    q = sp.symbols("x2 y2 z2 psi2 theta2 phi2 phi82 theta82")
    L, H = sp.symbols("L H")

    def rot(axis, a):
        c, s = sp.cos(a), sp.sin(a)
        return {"x": sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]]),
                "y": sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
                "z": sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]

    A2 = rot("z", q[3]) * rot("y", q[4]) * rot("x", q[5])
    A8 = A2 * rot("x", q[6]) * rot("y", q[7])
    r8 = sp.Matrix(q[:3]) + A2 * sp.Matrix([-L, 0, 0]) + A8 * sp.Matrix([0, 0, H])
    H8 = r8.jacobian(q)
    columns = []
    for qj in q:
        W = A8.T * A8.diff(qj)
        columns.append([W[2, 1], W[0, 2], W[1, 0]])
    G8 = sp.Matrix(columns).T
    return sp.lambdify([*q, L, H], H8, "numpy"), sp.lambdify(q, G8, "numpy")
# END SOLUTION
