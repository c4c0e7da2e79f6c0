r"""Exercise 7: contact point and tangents of a toroidal wheel (chapter 6, the scooter model).

The scooter's tyres are tori: the wheel centre circle has radius :math:`R` and the tyre tube
radius :math:`e` (:math:`e = 0.2R`). A point of the tyre surface is described by two angles, the
longitudinal :math:`\xi` (around the wheel) and the transversal :math:`\eta` (around the tube).
For a wheel with centre :math:`r` and rotation :math:`A`, and with the wheel axis along local y,

.. math::

   r_P = r + A R_y(\xi) (R, 0, 0)^T + A R_y(\xi) R_z(\eta) (e, 0, 0)^T

   t_L = \partial r_P / \partial\xi = A\,(-(R + e\cos\eta)\sin\xi,\; 0,\; -(R + e\cos\eta)\cos\xi)

   t_T = \partial r_P / \partial\eta = A\,(-e\sin\eta\cos\xi,\; e\cos\eta,\; e\sin\eta\sin\xi)

On flat ground the contact conditions are :math:`r_{P,z} = 0` and :math:`t_{L,z} = t_{T,z} = 0`
(the tyre touches the ground tangentially). The velocity of the material point of the wheel at
the contact (zero when it rolls without slipping) is

.. math::

   v_P = \dot r + A(\omega \times \bar r), \qquad
   \bar r = ((R + e\cos\eta)\cos\xi,\; e\sin\eta,\; -(R + e\cos\eta)\sin\xi)

with :math:`\omega` the wheel's local angular velocity.

Tasks
-----
1. ``contact_point(r, A, xi, eta, R, e)``: :math:`r_P` (m), shape (3,).
2. ``tangents(A, xi, eta, R, e)``: the pair ``(tL, tT)`` (m/rad), each shape (3,).
3. ``contact_velocity(rdot, A, w, xi, eta, R, e)``: :math:`v_P` (m/s), shape (3,); ``rdot`` and
   ``w`` (local, rad/s) have shape (3,).

What the graders check: the point lies on the torus; an upright wheel touches the ground at its
lowest point with horizontal tangents; the tangents are the derivatives of :math:`r_P`
(finite differences); :math:`v_P` is the velocity of the material point.
"""
import numpy as np

__all__ = ["contact_point", "tangents", "contact_velocity"]


def Ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def contact_point(r, A, xi, eta, R, e):
    """r_P = r + A Ry(xi) (R, 0, 0) + A Ry(xi) Rz(eta) (e, 0, 0), shape (3,)."""
    # BEGIN SOLUTION
    # HINT: translate the formula literally with Ry, Rz and the @ operator.
    A = np.asarray(A, dtype=float)
    return np.asarray(r, dtype=float) + A @ Ry(xi) @ [R, 0.0, 0.0] + A @ Ry(xi) @ Rz(eta) @ [e, 0.0, 0.0]
    # END SOLUTION


def tangents(A, xi, eta, R, e):
    """(tL, tT): derivatives of r_P with respect to xi and eta, each shape (3,)."""
    # BEGIN SOLUTION
    # HINT: build the two local vectors of the statement and multiply each by A.
    A = np.asarray(A, dtype=float)
    rho = R + e * np.cos(eta)
    tL = A @ [-rho * np.sin(xi), 0.0, -rho * np.cos(xi)]
    tT = A @ [-e * np.sin(eta) * np.cos(xi), e * np.cos(eta), e * np.sin(eta) * np.sin(xi)]
    return tL, tT
    # END SOLUTION


def contact_velocity(rdot, A, w, xi, eta, R, e):
    """v_P = rdot + A (w x rbar), shape (3,)."""
    # BEGIN SOLUTION
    # HINT: rbar is the contact point relative to the centre in wheel components; use np.cross(w, rbar).
    rho = R + e * np.cos(eta)
    rbar = np.array([rho * np.cos(xi), e * np.sin(eta), -rho * np.sin(xi)])
    return np.asarray(rdot, dtype=float) + np.asarray(A, dtype=float) @ np.cross(w, rbar)
    # END SOLUTION
