"""The readable backend: ``sympy.lambdify`` pieces, assembled as the book writes them.

Book section 10.2. Each symbolic piece of the
:class:`~scooter.toolkit.system.DerivedModel` becomes a numpy function of
``(q, qd, t, p, u)``; :meth:`LambdifyBackend.mass_matrix_and_forces` then
reads exactly like equations (3.8) of the book::

    M  = L.T @ Mhat @ L
    Q  = L.T @ Qhat
    Qv = L.T @ (Qhat_v - Mhat @ lqd)
"""
from __future__ import annotations

import sys
import time

import numpy as np
import sympy as sp

from .base import Backend

__all__ = ["LambdifyBackend"]


class LambdifyBackend(Backend):
    """Numpy functions made by ``sympy.lambdify`` (with common-subexpression elimination)."""

    name = "lambdify"

    def __init__(self, model, progress: bool = True):
        super().__init__(model)
        start = time.perf_counter()
        args = [model.q, model.qd, model.t, model.parameters, model.inputs]
        pieces = {
            "L": model.L, "lqd": model.lqd, "Mhat": model.Mhat, "Qhat": model.Qhat,
            "Qhat_v": model.Qhat_v, "C": model.C, "Cq": model.Cq, "Ct": model.Ct, "B": model.B,
            "Ddot_qd": model.Ddot_qd, "Edot": model.Edot,
            "positions": model.positions, "potential": sp.Matrix([model.potential]),
            "rotations": sp.Matrix.vstack(*model.rotations),
            "points": sp.Matrix.vstack(*[v.T for v in model.points.values()])
            if model.points else sp.zeros(0, 3),
        }
        self._f = {}
        for name, expr in pieces.items():
            if progress:
                print(f"[lambdify {time.perf_counter() - start:5.1f} s] {name} {expr.shape}",
                      file=sys.stderr, flush=True)
            self._f[name] = sp.lambdify(args, expr, modules="numpy", cse=True)
        self._point_names = list(model.points)
        self._zero_qd = np.zeros(self.n)
        self._t0 = 0.0
        self.build_seconds = time.perf_counter() - start

    def _eval(self, name, q, qd, t, p, u):
        out = self._f[name](q, qd, t, p, u)
        return np.asarray(out, dtype=float)

    # -- the book's equations --------------------------------------------------------------
    def mass_matrix_and_forces(self, t, q, qd, p, u):
        L = self._eval("L", q, qd, t, p, u)                 # 6k x n: [H; G]
        lqd = self._eval("lqd", q, qd, t, p, u).ravel()     # 6k: [h qd; g qd]
        Mhat = self._eval("Mhat", q, qd, t, p, u)           # 6k x 6k
        Qhat = self._eval("Qhat", q, qd, t, p, u).ravel()   # applied forces and moments
        Qhat_v = self._eval("Qhat_v", q, qd, t, p, u).ravel()  # -w x (I w)
        M = L.T @ Mhat @ L
        Q = L.T @ Qhat
        Qv = L.T @ (Qhat_v - Mhat @ lqd)
        return M, Q + Qv

    def constraint_terms(self, t, q, qd, p, u):
        C = self._eval("C", q, qd, t, p, u).ravel()
        Cq = self._eval("Cq", q, qd, t, p, u)
        Ct = self._eval("Ct", q, qd, t, p, u).ravel()
        B = self._eval("B", q, qd, t, p, u)
        D = np.vstack([Cq, B])                               # D = [C_q; B]
        E = np.concatenate([Ct, np.zeros(B.shape[0])])       # E = [C_t; 0]
        Ddot_qd = self._eval("Ddot_qd", q, qd, t, p, u).ravel()
        Edot = self._eval("Edot", q, qd, t, p, u).ravel()
        return C, D, E, Ddot_qd, Edot

    # -- outputs -------------------------------------------------------------------------
    def body_positions(self, q, p):
        return self._eval("positions", q, self._zero_qd, self._t0, p, self._u0()).reshape(-1, 3)

    def body_rotations(self, q, p):
        return self._eval("rotations", q, self._zero_qd, self._t0, p, self._u0()).reshape(-1, 3, 3)

    def points(self, q, p):
        arr = self._eval("points", q, self._zero_qd, self._t0, p, self._u0()).reshape(-1, 3)
        return dict(zip(self._point_names, arr))

    def potential_energy(self, q, p):
        return float(self._eval("potential", q, self._zero_qd, self._t0, p, self._u0()).ravel()[0])

    def _u0(self):
        return np.zeros(len(self.model.inputs))
