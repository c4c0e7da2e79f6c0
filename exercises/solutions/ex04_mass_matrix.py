r"""Exercise 4: Mhat, L and the reduced mass matrix of a two-body system (chapter 3, Newton-Euler).

A double pendulum swings in the x-z plane: two rigid bars hang from a pin at the origin, the
second pinned to the end of the first. The coordinates are the absolute angle of bar 1 and the
relative angle of bar 2, :math:`q = (\theta_1, \theta_2)` (rad), both about y:

.. math::

   \begin{aligned}
   A_1 &= R_y(\theta_1), & r_1 &= A_1 (0, 0, -l_1/2),\\
   A_2 &= A_1 R_y(\theta_2), & r_2 &= A_1 (0, 0, -l_1) + A_2 (0, 0, -l_2/2).
   \end{aligned}

The Newton-Euler equations of both bodies are stacked and projected on the coordinates:

.. math::

   \begin{aligned}
   L &= \begin{bmatrix} H_1 \\ H_2 \\ G_1 \\ G_2 \end{bmatrix} &&(12\times 2),\\
   \hat M &= \mathrm{blockdiag}(m_1 I_3,\; m_2 I_3,\; I_1,\; I_2) &&(12\times 12),\\
   M &= L^T \hat M L &&(2\times 2)
   \end{aligned}

with :math:`H_i = \partial r_i/\partial q` (m/rad), :math:`G_i = \partial\omega_i/\partial\dot q`
(local components) and the local inertia tensors :math:`I_i` (kg m^2, (3, 3)). The blocks may
come in another order than the one above, provided :math:`\hat M` and :math:`L` use the same one
(the product :math:`M` is then the same).

Tasks
-----
1. ``Mhat(m1, m2, I1, I2)``: the (12, 12) block-diagonal matrix.
2. ``L_matrix(q, l1, l2)``: the (12, 2) stack of Jacobians.
3. ``reduced_mass_matrix(q, m1, m2, I1, I2, l1, l2)``: :math:`M = L^T \hat M L`, (2, 2), kg m^2.

What the graders check: the block structure of :math:`\hat M`; :math:`L` by finite differences; that
:math:`M` is symmetric positive definite and equals the textbook double-pendulum mass matrix; the
kinetic energy :math:`\tfrac12 \dot q^T M \dot q` against the sum over the bodies.
"""
import numpy as np

__all__ = ["Mhat", "L_matrix", "reduced_mass_matrix"]


def Ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Mhat(m1, m2, I1, I2):
    """blockdiag(m1 I3, m2 I3, I1, I2), shape (12, 12)."""
    # BEGIN SOLUTION
    # HINT: start from np.zeros((12, 12)) and fill the four 3x3 diagonal blocks, in the order of L.
    M = np.zeros((12, 12))
    M[0:3, 0:3] = m1 * np.eye(3)
    M[3:6, 3:6] = m2 * np.eye(3)
    M[6:9, 6:9] = I1
    M[9:12, 9:12] = I2
    return M
    # END SOLUTION


def L_matrix(q, l1, l2):
    """[H1; H2; G1; G2], shape (12, 2)."""
    # BEGIN SOLUTION
    # HINT: write r1, r2 in components (Ry(a) (0, 0, -l) = (-l sin a, 0, -l cos a)) and differentiate;
    # HINT: both bars rotate about y, so each G_i has its only non-zero entries in its middle row.
    t1, t2 = q
    s1, c1, s12, c12 = np.sin(t1), np.cos(t1), np.sin(t1 + t2), np.cos(t1 + t2)
    H1 = np.array([[-l1 / 2 * c1, 0.0], [0.0, 0.0], [l1 / 2 * s1, 0.0]])
    H2 = np.array([[-l1 * c1 - l2 / 2 * c12, -l2 / 2 * c12], [0.0, 0.0], [l1 * s1 + l2 / 2 * s12, l2 / 2 * s12]])
    G1 = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    G2 = np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    return np.vstack([H1, H2, G1, G2])
    # END SOLUTION


def reduced_mass_matrix(q, m1, m2, I1, I2, l1, l2):
    """M = L^T Mhat L, shape (2, 2)."""
    # BEGIN SOLUTION
    # HINT: reuse your two functions: M is the projection of Mhat on the coordinates (statement).
    L = L_matrix(q, l1, l2)
    return L.T @ Mhat(m1, m2, I1, I2) @ L
    # END SOLUTION
