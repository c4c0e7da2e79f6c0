"""Newton-Euler assembly (book chapter 3): checked against Lagrange's equations."""
import numpy as np
import sympy as sp

from scooter_fixtures import lambdify_backend, model, thesis_state  # noqa: F401
from scooter.toolkit.kinematics import Frame
from scooter.toolkit.newton_euler import (RigidBody, applied_loads_hat, inertia_tensor,
                                          mass_matrix_hat, reduced_mass_matrix, generalized_forces,
                                          stacked_jacobians, velocity_forces, velocity_loads_hat)
from scooter.models.parameters import Parameters


def _double_pendulum():
    """Two slender links hinged about y, swinging in the x-z plane under gravity."""
    th1, th2, u1, u2 = sp.symbols("theta1 theta2 u1 u2")
    m1, m2, l1, l2, g = sp.symbols("m1 m2 l1 l2 g", positive=True)
    rates = {th1: u1, th2: u2}
    F1 = Frame.ground().rotated("y", th1, rates)
    F2 = F1.rotated("y", th2, rates)
    r1 = F1.to_global([0, 0, -l1 / 2])
    r2 = F1.to_global([0, 0, -l1]) + F2.to_global([0, 0, -l2 / 2])
    b1 = RigidBody("1", F1, r1, m1, inertia_tensor(m1 * l1**2 / 12, m1 * l1**2 / 12, 0))
    b2 = RigidBody("2", F2, r2, m2, inertia_tensor(m2 * l2**2 / 12, m2 * l2**2 / 12, 0))
    for b in (b1, b2):
        b.add_force([0, 0, -b.mass * g])
    return [b1, b2], [th1, th2], [u1, u2]


def test_two_body_equations_match_lagrange():
    bodies, q, qd = _double_pendulum()
    L, lqd = stacked_jacobians(bodies, q, qd)
    Mhat = mass_matrix_hat(bodies)
    M = reduced_mass_matrix(L, Mhat)
    Q = generalized_forces(L, applied_loads_hat(bodies))
    Qv = velocity_forces(L, velocity_loads_hat(bodies), Mhat, lqd)
    # Lagrange: T = qd^T M qd / 2 computed body by body; V = sum m g z
    vel = [b.position.jacobian(q) * sp.Matrix(qd) for b in bodies]
    T = sum(b.mass * v.dot(v) / 2 + (b.w.T * b.inertia * b.w)[0] / 2 for b, v in zip(bodies, vel))
    g = sp.Symbol("g", positive=True)
    V = sum(b.mass * g * b.position[2] for b in bodies)
    assert sp.simplify(M - sp.hessian(T, qd)) == sp.zeros(2, 2)
    assert sp.simplify(M[0, 1] - M[1, 0]) == 0
    # d/dt dT/dqd - dT/dq + dV/dq = 0 is M qdd - (Q + Qv) = 0
    qdd = sp.symbols("a1 a2")
    lagrange = []
    for qi, ui in zip(q, qd):
        dTdu = sp.diff(T, ui)
        ddt = sum(sp.diff(dTdu, a) * b for a, b in zip(q + qd, list(qd) + list(qdd)))
        lagrange.append(ddt - sp.diff(T, qi) + sp.diff(V, qi))
    newton_euler = M * sp.Matrix(qdd) - Q - Qv
    assert sp.simplify(sp.Matrix(lagrange) - newton_euler) == sp.zeros(2, 1)


def test_scooter_mass_matrix_is_symmetric_and_gives_kinetic_energy(lambdify_backend, thesis_state):
    be = lambdify_backend
    q0, qd0 = thesis_state
    p = Parameters().vector()
    u = np.zeros(8)
    rng = np.random.default_rng(3)
    q = q0 + 0.05 * rng.standard_normal(17)
    qd = rng.standard_normal(17)
    M, _ = be.mass_matrix_and_forces(0.0, q, qd, p, u)
    np.testing.assert_allclose(M, M.T, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > -1e-10
    # massless contact coordinates: their rows and columns of M vanish
    np.testing.assert_array_equal(M[13:, :], 0.0)
    # T = qd^T M qd / 2 equals the sum over bodies of m v^2/2 + w.I w/2
    L = be._eval("L", q, qd, 0.0, p, u)
    v, w = (L[:21] @ qd).reshape(7, 3), (L[21:] @ qd).reshape(7, 3)
    params = Parameters()
    T_bodies = sum(0.5 * params[f"m{i}"] * v[k] @ v[k] + 0.5 * w[k] @ params.inertia(i) @ w[k]
                   for k, i in enumerate(range(2, 9)))
    assert np.isclose(0.5 * qd @ M @ qd, T_bodies, rtol=1e-12)


def test_static_equilibrium_forces_balance_weight(lambdify_backend, thesis_state):
    """At rest, the generalized force on z2 is the total weight (the only load on it)."""
    be = lambdify_backend
    q0, _ = thesis_state
    p = Parameters().vector()
    _, f = be.mass_matrix_and_forces(0.0, q0, np.zeros(17), p, np.zeros(8))
    assert np.isclose(f[2], -87.25 * 9.81, rtol=1e-12)
