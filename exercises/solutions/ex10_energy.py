r"""Exercise 10: an energy function (chapter 8, simulations).

Energy is the first check of a simulation: without damping and drive the total mechanical energy
of the scooter must stay constant, and with them its change must equal the work done. For a
system of :math:`k` rigid bodies with masses :math:`m_i`, local inertia tensors :math:`I_i`,
centre-of-gravity velocities :math:`v_i` (global) and local angular velocities
:math:`\omega_i`, heights :math:`z_i` of the centres of gravity, and springs of stiffness
:math:`k_j` stretched by :math:`s_j`:

.. math::

   \begin{aligned}
   T &= \sum_i \tfrac12 m_i |v_i|^2 + \tfrac12 \omega_i^T I_i \omega_i, \\
   V &= \sum_i m_i g z_i + \sum_j \tfrac12 k_j s_j^2, \qquad E = T + V .
   \end{aligned}

(For the scooter the springs are the front suspension, :math:`\tfrac12 k_4 s_{43}^2`, and the
rear one, :math:`\tfrac12 k_6 \theta_{62}^2`.)

Tasks
-----
1. ``kinetic_energy(m, I, v, w)``: :math:`T` in J; ``m`` (k,) kg, ``I`` (k, 3, 3) kg m^2,
   ``v`` (k, 3) m/s, ``w`` (k, 3) rad/s.
2. ``potential_energy(m, z, g, k, s)``: :math:`V` in J; ``m``, ``z`` (k,), ``g`` m/s^2,
   ``k``, ``s`` (j,) (N/m and m, or N m/rad and rad).
3. ``mechanical_energy(m, I, v, w, z, g, k, s)``: :math:`E = T + V` in J.

All return a float. What the graders check: a single body (with a product of inertia); the
potential of weight and springs; that :math:`E` is constant along an elastic pendulum and along a
tumbling asymmetric body; and the energy balance :math:`E(t) - E(0) = \int (\tau\omega - c\dot s^2)\,dt`
of a driven, damped system.
"""
import numpy as np

__all__ = ["kinetic_energy", "potential_energy", "mechanical_energy"]


def kinetic_energy(m, I, v, w):
    """T = sum 1/2 m_i |v_i|^2 + 1/2 w_i^T I_i w_i (J)."""
    # BEGIN SOLUTION
    # HINT: sum 1/2 m |v|^2 and 1/2 w^T I w over the bodies, with the whole tensor I of each body
    # HINT: (np.einsum can do the per-body products in one go).
    m = np.atleast_1d(np.asarray(m, dtype=float))
    I = np.asarray(I, dtype=float).reshape(-1, 3, 3)
    v = np.asarray(v, dtype=float).reshape(-1, 3)
    w = np.asarray(w, dtype=float).reshape(-1, 3)
    return float(0.5 * np.sum(m * np.sum(v * v, axis=1)) + 0.5 * np.einsum("ki,kij,kj->", w, I, w))
    # END SOLUTION


def potential_energy(m, z, g, k, s):
    """V = sum m_i g z_i + sum 1/2 k_j s_j^2 (J)."""
    # BEGIN SOLUTION
    # HINT: two sums; z is measured upwards, so a higher body has more potential energy.
    m, z, k, s = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (m, z, k, s))
    return float(np.sum(m * g * z) + 0.5 * np.sum(k * s * s))
    # END SOLUTION


def mechanical_energy(m, I, v, w, z, g, k, s):
    """E = T + V (J)."""
    # BEGIN SOLUTION
    # HINT: add your two functions.
    return kinetic_energy(m, I, v, w) + potential_energy(m, z, g, k, s)
    # END SOLUTION
