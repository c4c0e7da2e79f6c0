"""Newton-Euler equations in body axes and their projection onto the coordinates.

Book chapter 3 (*Newton-Euler equations*). For each body ``i`` with mass ``m_i``,
local inertia tensor ``I_i``, CG position ``r_i`` and local angular velocity
``w_i``:

.. math::

    m_i a_i = F_i, \\qquad I_i \\alpha_i + w_i \\times (I_i w_i) = M_i .

With ``a_i = H_i qdd + h_i qd`` and ``alpha_i = G_i qdd + g_i qd`` and the stacks

* ``L = [H_1; ...; H_k; G_1; ...; G_k]`` (6k x n), ``l qd`` likewise,
* ``Mhat = blockdiag(m_1 I3, ..., m_k I3, I_1, ..., I_k)`` (6k x 6k),
* ``Qhat = [F_1; ...; F_k; M_1; ...; M_k]`` (global forces, local moments),
* ``Qhat_v = [0; ...; 0; -w_1 x (I_1 w_1); ...]``,

the principle of virtual power gives ``M qdd = Q + Qv`` with

.. math:: M = L^T \\hat M L, \\quad Q = L^T \\hat Q, \\quad Q_v = L^T (\\hat Q_v - \\hat M\\, l\\, \\dot q).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from .kinematics import Frame, convective_term, position_jacobian, angular_velocity_jacobian

__all__ = [
    "RigidBody",
    "inertia_tensor",
    "mass_matrix_hat",
    "stacked_jacobians",
    "applied_loads_hat",
    "velocity_loads_hat",
    "reduced_mass_matrix",
    "generalized_forces",
    "velocity_forces",
]


def inertia_tensor(ixx, iyy, izz, ixy=0, ixz=0, iyz=0):
    """Symmetric 3 x 3 inertia tensor from its six entries (kg m^2, local axes).

    The off-diagonal arguments are the *tensor entries* (as the thesis writes
    them), not products of inertia with a minus sign.
    """
    return sp.Matrix([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


@dataclass
class RigidBody:
    """A rigid body: its frame (``A``, ``w``), CG position, mass and local inertia.

    Book section 3.1. ``position`` is the global CG position ``r(q)``;
    ``frame`` holds ``A(q)`` and the local angular velocity ``w(q, qd)``.
    The applied force (global components, at the CG) and moment (local
    components) start at zero and are accumulated with :meth:`add_force` and
    :meth:`add_moment`.
    """

    name: str
    frame: Frame
    position: sp.Matrix
    mass: sp.Expr
    inertia: sp.Matrix
    force: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))
    moment: sp.Matrix = field(default_factory=lambda: sp.zeros(3, 1))

    def __post_init__(self):
        self.position = sp.Matrix(self.position)
        self.inertia = sp.Matrix(self.inertia)
        if self.position.shape != (3, 1):
            raise ValueError(f"body {self.name}: position must be a 3-vector")
        if self.inertia.shape != (3, 3) or self.inertia != self.inertia.T:
            raise ValueError(f"body {self.name}: inertia must be a symmetric 3 x 3 matrix")

    @property
    def A(self):
        """Rotation matrix, local to global."""
        return self.frame.A

    @property
    def w(self):
        """Angular velocity, local components."""
        return self.frame.w

    def add_force(self, F_global):
        """Add a force acting at the CG, in global components (N)."""
        self.force = self.force + sp.Matrix(F_global)

    def add_moment(self, M_local):
        """Add a moment, in the body's local components (N m)."""
        self.moment = self.moment + sp.Matrix(M_local)


def mass_matrix_hat(bodies):
    """``Mhat = blockdiag(m_1 I3, ..., m_k I3, I_1, ..., I_k)`` (6k x 6k), book section 3.2."""
    blocks = [b.mass * sp.eye(3) for b in bodies] + [b.inertia for b in bodies]
    return sp.diag(*blocks)


def stacked_jacobians(bodies, q, qd):
    """``L = [H; G]`` (6k x n) and the convective accelerations ``l qd`` (6k), book section 3.2.

    ``H_i = dr_i/dq``, ``G_i = dw_i/dqd``; ``l qd`` stacks ``h_i qd`` and ``g_i qd``
    computed by :func:`~scooter.toolkit.kinematics.convective_term`.
    """
    H = [position_jacobian(b.position, q) for b in bodies]
    G = [angular_velocity_jacobian(b.w, qd) for b in bodies]
    qd_vec = sp.Matrix(list(qd))
    hqd = [convective_term(Hi * qd_vec, q, qd) for Hi in H]
    gqd = [convective_term(b.w, q, qd) for b in bodies]
    L = sp.Matrix.vstack(*H, *G)
    lqd = sp.Matrix.vstack(*hqd, *gqd)
    return L, lqd


def applied_loads_hat(bodies):
    """``Qhat = [F_1; ...; F_k; M_1; ...; M_k]`` (6k), book section 3.2."""
    return sp.Matrix.vstack(*[b.force for b in bodies], *[b.moment for b in bodies])


def velocity_loads_hat(bodies):
    """``Qhat_v = [0; ...; 0; -w_1 x (I_1 w_1); ...]`` (6k), book section 3.2."""
    gyro = [-b.w.cross(b.inertia * b.w) for b in bodies]
    return sp.Matrix.vstack(sp.zeros(3 * len(bodies), 1), *gyro)


def reduced_mass_matrix(L, Mhat):
    """``M = L^T Mhat L`` (n x n), book section 3.3."""
    return L.T * Mhat * L


def generalized_forces(L, Qhat):
    """``Q = L^T Qhat`` (n), book section 3.3."""
    return L.T * Qhat


def velocity_forces(L, Qhat_v, Mhat, lqd):
    """``Qv = L^T (Qhat_v - Mhat l qd)`` (n), book section 3.3."""
    return L.T * (Qhat_v - Mhat * lqd)
