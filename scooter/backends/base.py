"""The contract every backend fulfils (book section 10.1).

To write a backend:

1. Subclass :class:`Backend`; the constructor takes the
   :class:`~scooter.toolkit.system.DerivedModel`, optionally ``progress`` (print what the
   build is doing) and keyword options of your own.
2. Implement :meth:`Backend.mass_matrix_and_forces`: ``M`` (n x n) and
   ``Q + Qv`` (n) at ``(t, q, qd, p, u)``.
3. Implement :meth:`Backend.constraint_terms`: ``C`` (mh), ``D`` (m x n),
   ``E`` (m), ``Ddot qd`` (m), ``Edot`` (m).
4. Implement :meth:`Backend.body_positions`, :meth:`Backend.body_rotations`,
   :meth:`Backend.points` and :meth:`Backend.potential_energy`.
5. Optionally override :meth:`Backend.accelerations` (the augmented solve)
   with something faster; it must return the same numbers.
6. Register it: ``register_backend("name", YourBackend)``; the agreement tests
   compare every registered backend with ``lambdify``.

Arguments everywhere: ``t`` (s), ``q`` (n), ``qd`` (n), ``p`` (parameter vector
in ``model.parameters`` order), ``u`` (input vector in ``model.inputs`` order).
"""
from __future__ import annotations

import numpy as np

from ..toolkit.constraints import baumgarte_rhs

__all__ = ["Backend"]


class Backend:
    """Numerical equations of motion of a derived model; see the module docstring."""

    name = "base"

    def __init__(self, model):
        self.model = model
        self.n = len(model.q)
        self.mh = len(model.holonomic_names)
        self.m = self.mh + len(model.nonholonomic_names)

    # -- hooks ---------------------------------------------------------------------------
    def mass_matrix_and_forces(self, t, q, qd, p, u):
        """``M`` (n x n) and ``Q + Qv`` (n)."""
        raise NotImplementedError

    def constraint_terms(self, t, q, qd, p, u):
        """``C`` (mh), ``D`` (m x n), ``E`` (m), ``Ddot qd`` (m), ``Edot`` (m)."""
        raise NotImplementedError

    def body_positions(self, q, p):
        """CG positions of the bodies, (k, 3), m."""
        raise NotImplementedError

    def body_rotations(self, q, p):
        """Rotation matrices of the bodies, (k, 3, 3)."""
        raise NotImplementedError

    def points(self, q, p):
        """Named points of the model (e.g. contact points): dict name -> (3,), m."""
        raise NotImplementedError

    def potential_energy(self, q, p):
        """Potential energy of gravity and springs, J."""
        raise NotImplementedError

    # -- shared --------------------------------------------------------------------------
    def augmented_system(self, t, q, qd, p, u, alpha, beta):
        """The matrix ``[[M, D^T], [D, 0]]`` and right-hand side of book section 5.3."""
        A, b, _M, _C, _D = self._augmented(t, q, qd, p, u, alpha, beta)
        return A, b

    def _augmented(self, t, q, qd, p, u, alpha, beta):
        """``A, b`` of the augmented system and the ``M, C, D`` they were built from."""
        M, f = self.mass_matrix_and_forces(t, q, qd, p, u)
        C, D, E, Ddot_qd, Edot = self.constraint_terms(t, q, qd, p, u)
        mh = self.mh
        Cdot = D[:mh] @ qd + E[:mh]
        Bqd = D[mh:] @ qd
        gamma = baumgarte_rhs(Ddot_qd, Edot, Cdot, Bqd, C, alpha, beta)
        n, m = self.n, self.m
        A = np.zeros((n + m, n + m))
        A[:n, :n] = M
        A[:n, n:] = D.T
        A[n:, :n] = D
        return A, np.concatenate([f, gamma]), M, C, D

    def accelerations(self, t, q, qd, p, u, alpha=50.0, beta=50.0):
        """``(qdd, lambda)`` from the augmented system with Baumgarte stabilisation."""
        A, b = self.augmented_system(t, q, qd, p, u, alpha, beta)
        x = np.linalg.solve(A, b)
        return x[:self.n], x[self.n:]

    def rhs(self, t, y, p, u, alpha=50.0, beta=50.0):
        """State derivative ``[qd; qdd]`` for ``y = [q; qd]``."""
        q, qd = y[:self.n], y[self.n:]
        qdd, _ = self.accelerations(t, q, qd, p, u, alpha, beta)
        return np.concatenate([qd, qdd])

    def residuals(self, t, q, qd, p, u):
        """Constraint residuals: ``C`` (mh, holonomic) then ``B qd`` (mn, nonholonomic)."""
        C, D, _E, _Dd, _Ed = self.constraint_terms(t, q, qd, p, u)
        return np.concatenate([C, D[self.mh:] @ qd])

    def kinetic_energy(self, t, q, qd, p, u):
        """``T = qd^T M qd / 2``, J."""
        M, _ = self.mass_matrix_and_forces(t, q, qd, p, u)
        return 0.5 * qd @ M @ qd

    def energy(self, t, q, qd, p, u):
        """Total mechanical energy ``T + V``, J."""
        return self.kinetic_energy(t, q, qd, p, u) + self.potential_energy(q, p)

    def sample(self, t, q, qd, p, u, alpha=50.0, beta=50.0):
        """Everything a result stores about one state, each hook called once.

        Returns a dict with ``lam`` (m), ``residual`` (m), ``energy`` (J),
        ``positions`` (k, 3), ``rotations`` (k, 3, 3) and ``points`` (dict).
        """
        A, b, M, C, D = self._augmented(t, q, qd, p, u, alpha, beta)
        Bqd = D[self.mh:] @ qd
        try:
            lam = np.linalg.solve(A, b)[self.n:]
        except np.linalg.LinAlgError:
            lam = np.full(self.m, np.nan)
        return {"lam": lam, "residual": np.concatenate([C, Bqd]),
                "energy": 0.5 * qd @ M @ qd + self.potential_energy(q, p),
                "positions": self.body_positions(q, p), "rotations": self.body_rotations(q, p),
                "points": self.points(q, p)}
