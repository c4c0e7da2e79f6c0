r"""Exercise 9: the initial velocity problem by coordinate partitioning (chapter 7, initial conditions).

The initial speeds must satisfy the velocity constraints :math:`D(q)\,\dot q + E = 0`
(:math:`D` is (m, n): the holonomic rows :math:`C_q` and the nonholonomic rows :math:`B`;
:math:`E = [C_t; 0]`). Split the coordinates into :math:`n - m` *independent* ones, whose speeds
are chosen (the scooter: :math:`\dot y_2, \dot\phi_2, \dot\theta_{54}, \dot\xi_5, \dot\xi_7`), and
:math:`m` *dependent* ones, which are solved for:

.. math::

   D_d\,\dot q_d = -D_i\,\dot q_i - E

where :math:`D_d` and :math:`D_i` are the columns of :math:`D` of the dependent and independent
coordinates. :math:`D_d` must be invertible; a good choice of independent coordinates can be
read off a QR factorisation of :math:`D` with column pivoting: the first :math:`m` pivot columns
are the best-conditioned dependent set.

Tasks
-----
1. ``partition(D, independent)``: return ``(D_d, D_i, dependent)`` where ``independent`` is a
   list of column indices, ``dependent`` the sorted remaining indices, ``D_d = D[:, dependent]``
   and ``D_i = D[:, independent]``.
2. ``solve_velocities(D, E, independent, qd_independent)``: the full speed vector (n,) with the
   given independent speeds and the dependent ones from the formula above.
3. ``choose_independent(D)``: a sorted list of :math:`n - m` independent indices for which
   :math:`D_d` is invertible (use ``scipy.linalg.qr(D, pivoting=True)``).

What the graders check: the partition; that the speeds satisfy :math:`D\dot q + E = 0` and keep
the given independent speeds; the four-bar linkage's speeds against finite differences of its
position; a rolling disc; that the chosen dependent columns are invertible.
"""
import numpy as np
import scipy.linalg

__all__ = ["partition", "solve_velocities", "choose_independent"]


def partition(D, independent):
    """(D_d, D_i, dependent): columns of the dependent and independent coordinates."""
    # BEGIN SOLUTION
    # HINT: the dependent coordinates are all the others, in increasing order; numpy selects columns
    # HINT: with a list of indices.
    D = np.atleast_2d(np.asarray(D, dtype=float))
    independent = [int(j) for j in independent]
    dependent = [j for j in range(D.shape[1]) if j not in independent]
    return D[:, dependent], D[:, independent], dependent
    # END SOLUTION


def solve_velocities(D, E, independent, qd_independent):
    """Full speed vector (n,) with D qd + E = 0 and qd[independent] = qd_independent."""
    # BEGIN SOLUTION
    # HINT: solve D_d qd_d = -D_i qd_i - E with np.linalg.solve and put both parts into one vector.
    D_d, D_i, dependent = partition(D, independent)
    qd_i = np.asarray(qd_independent, dtype=float)
    qd = np.zeros(D_d.shape[1] + D_i.shape[1])
    qd[list(independent)] = qd_i
    qd[dependent] = np.linalg.solve(D_d, -D_i @ qd_i - np.asarray(E, dtype=float))
    return qd
    # END SOLUTION


def choose_independent(D):
    """Sorted list of n - m independent coordinate indices with invertible D_d."""
    # BEGIN SOLUTION
    # HINT: QR with column pivoting (scipy.linalg.qr) orders the columns from the most to the least
    # HINT: independent: the best dependent coordinates come first.
    D = np.atleast_2d(np.asarray(D, dtype=float))
    m = D.shape[0]
    _, _, perm = scipy.linalg.qr(D, pivoting=True)
    return sorted(int(j) for j in perm[m:])
    # END SOLUTION
