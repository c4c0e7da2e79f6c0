r"""Exercise 6: the Baumgarte right-hand side (chapter 5, Baumgarte stabilisation).

With holonomic constraints :math:`C(q, t) = 0` (:math:`m_h` rows) and nonholonomic ones
:math:`B(q)\dot q = 0` (:math:`m_n` rows), the equations of motion are the augmented system

.. math::

   \begin{bmatrix} M & D^T \\ D & 0 \end{bmatrix}
   \begin{bmatrix} \ddot q \\ \lambda \end{bmatrix} =
   \begin{bmatrix} Q \\ \gamma \end{bmatrix}, \qquad D = \begin{bmatrix} C_q \\ B \end{bmatrix}

Differentiating the constraints only asks for :math:`\ddot C = 0`, so numerical errors in
:math:`C` and :math:`\dot C` drift. Baumgarte replaces it by the damped
:math:`\ddot C + 2\alpha\dot C + \beta^2 C = 0` (and :math:`\tfrac{d}{dt}(B\dot q) + 2\alpha B\dot q = 0`),
which gives

.. math::

   \gamma = -\dot D\dot q - \dot E
            - 2\alpha \begin{bmatrix} \dot C \\ B\dot q \end{bmatrix}
            - \beta^2 \begin{bmatrix} C \\ 0 \end{bmatrix}

with :math:`\dot C = C_q\dot q + C_t`. The nonholonomic rows get only the :math:`2\alpha` term.

Tasks
-----
1. ``baumgarte_rhs(Ddot_qd, Edot, Cdot, Bqd, C, alpha, beta)``: :math:`\gamma`, shape
   :math:`(m,)` with :math:`m = m_h + m_n`. ``Ddot_qd`` and ``Edot`` have shape (m,), ``Cdot`` and
   ``C`` shape (m_h,), ``Bqd`` shape (m_n,); ``alpha`` and ``beta`` in 1/s. The arguments come in
   the order of the package's ``scooter.toolkit.constraints.baumgarte_rhs``: the velocity terms
   (``Cdot``, ``Bqd``) before the position term ``C``.
2. ``solve_augmented(M, D, Q, gamma)``: solve the augmented system; return ``(qdd, lam)`` with
   shapes (n,) and (m,). ``M`` is (n, n), ``D`` is (m, n).

What the graders check: each term of :math:`\gamma` separately; that the solution satisfies both
block rows; and that a Cartesian pendulum started off its constraint returns to it.
"""
import numpy as np

__all__ = ["baumgarte_rhs", "solve_augmented"]


def baumgarte_rhs(Ddot_qd, Edot, Cdot, Bqd, C, alpha, beta):
    """gamma = -Ddot qd - Edot - 2 alpha [Cdot; B qd] - beta^2 [C; 0], shape (m,)."""
    # BEGIN SOLUTION
    # HINT: every row gets the velocity-level terms; only the holonomic rows have a position-level
    # HINT: error to correct (section 5.3). np.concatenate stacks the rows.
    C, Cdot, Bqd = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (C, Cdot, Bqd))
    velocity = np.concatenate([Cdot, Bqd])
    position = np.concatenate([C, np.zeros_like(Bqd)])
    return -np.asarray(Ddot_qd, dtype=float) - np.asarray(Edot, dtype=float) \
        - 2 * alpha * velocity - beta**2 * position
    # END SOLUTION


def solve_augmented(M, D, Q, gamma):
    """Solve [[M, D^T], [D, 0]] [qdd; lam] = [Q; gamma]; return (qdd, lam)."""
    # BEGIN SOLUTION
    # HINT: assemble the square matrix of the statement and solve one linear system; then split.
    M, D = np.asarray(M, dtype=float), np.atleast_2d(np.asarray(D, dtype=float))
    n, m = M.shape[0], D.shape[0]
    K = np.block([[M, D.T], [D, np.zeros((m, m))]])
    x = np.linalg.solve(K, np.concatenate([np.asarray(Q, dtype=float), np.asarray(gamma, dtype=float)]))
    return x[:n], x[n:]
    # END SOLUTION
