"""Wheel-ground contact: the toroidal wheel of the scooter (book section 6.3).

A toroidal tyre is the surface swept by a circle of radius ``e`` (the tube)
whose centre runs on a circle of radius ``R`` in the wheel's x-z plane. A point
of the surface is located by two *contact coordinates*: ``xi`` (angle about the
wheel axle y, measured in the wheel frame) and ``eta`` (angle around the tube).
With ``A`` and ``r`` the wheel's rotation and centre:

* contact point ``r_P = r + A Ry(xi) (R,0,0) + A Ry(xi) Rz(eta) (e,0,0)``;
* longitudinal tangent ``t_L = A (-(R + e cos eta) sin xi, 0, -(R + e cos eta) cos xi)``;
* transversal tangent ``t_T = A (-e sin eta cos xi, e cos eta, e sin eta sin xi)``.

On flat ground ``z = 0`` the contact conditions are holonomic,
``r_P,z = 0``, ``t_L,z = 0``, ``t_T,z = 0`` (the surface touches the ground and
its tangent plane is the ground), and rolling without slip is nonholonomic:
the material point of the wheel at ``P`` has zero velocity,
``v_P = rdot + A (w x rbar)`` with ``rbar`` the contact point in wheel axes,
so ``v_P,x = v_P,y = 0``.

The knife-edge wheel (``e = 0`` with the contact found from the wheel plane) is
the limit the bicycle benchmark uses.
"""
from __future__ import annotations

import sympy as sp

from .kinematics import rot_y, rot_z

__all__ = ["ToroidalWheel", "KnifeEdgeWheel"]


class ToroidalWheel:
    """Contact geometry of a toroidal wheel rolling on the ground plane ``z = 0``.

    Parameters
    ----------
    body : RigidBody
        The wheel (its CG is the wheel centre).
    R, e : sympy expressions
        Radius of the centre circle of the torus and tube radius (m).
    xi, eta : sympy symbols
        Contact coordinates (rad), which are coordinates of the model.
    q, qd : sequences of sympy symbols
        Coordinates and speeds of the model (for the contact velocity).
    """

    def __init__(self, body, R, e, xi, eta, q, qd):
        self.body, self.R, self.e, self.xi, self.eta = body, R, e, xi, eta
        self.q, self.qd = list(q), list(qd)

    @property
    def local_contact_point(self):
        """``rbar``: the contact point in wheel axes (m), book section 6.3."""
        R, e, xi, eta = self.R, self.e, self.xi, self.eta
        rho = R + e * sp.cos(eta)
        return sp.Matrix([rho * sp.cos(xi), e * sp.sin(eta), -rho * sp.sin(xi)])

    @property
    def contact_point(self):
        """``r_P`` in global axes (m), book section 6.3."""
        R, e, xi, eta = self.R, self.e, self.xi, self.eta
        rel = rot_y(xi) * sp.Matrix([R, 0, 0]) + rot_y(xi) * rot_z(eta) * sp.Matrix([e, 0, 0])
        return self.body.position + self.body.frame.to_global(rel)

    @property
    def longitudinal_tangent(self):
        """``t_L`` in global axes, book section 6.3."""
        R, e, xi, eta = self.R, self.e, self.xi, self.eta
        rho = R + e * sp.cos(eta)
        return self.body.frame.to_global(sp.Matrix([-rho * sp.sin(xi), 0, -rho * sp.cos(xi)]))

    @property
    def transversal_tangent(self):
        """``t_T`` in global axes, book section 6.3."""
        e, xi, eta = self.e, self.xi, self.eta
        return self.body.frame.to_global(
            sp.Matrix([-e * sp.sin(eta) * sp.cos(xi), e * sp.cos(eta), e * sp.sin(eta) * sp.sin(xi)]))

    @property
    def contact_velocity(self):
        """``v_P = rdot + A (w x rbar)``: velocity of the wheel's material point at P, book section 6.3."""
        rdot = self.body.position.jacobian(self.q) * sp.Matrix(self.qd)
        return rdot + self.body.frame.to_global(self.body.w.cross(self.local_contact_point))

    def holonomic_constraints(self):
        """``(r_P,z, t_L,z, t_T,z)``: touching the ground with the tangent plane horizontal."""
        return [self.contact_point[2], self.longitudinal_tangent[2], self.transversal_tangent[2]]

    def nonholonomic_constraints(self):
        """``(v_P,x, v_P,y)``: rolling without slip."""
        v = self.contact_velocity
        return [v[0], v[1]]


class KnifeEdgeWheel:
    """Contact geometry of a knife-edge (thin disc) wheel on the ground plane ``z = 0``.

    The limit ``e -> 0`` of :class:`ToroidalWheel`, used by the Whipple bicycle
    benchmark (book section 9.2). The rim is the circle of radius ``R`` in the
    wheel's x-z plane; one contact coordinate ``xi`` (angle about the axle y, in
    wheel axes) locates the contact point:

    * ``r_P = r + A Ry(xi) (R, 0, 0)``;
    * rim tangent ``t_L = A (-R sin xi, 0, -R cos xi)``.

    The contact is the rim's lowest point, so the holonomic conditions are
    ``r_P,z = 0`` (touching) and ``t_L,z = 0`` (``r_P,z`` stationary along the
    rim); rolling without slip is ``v_P,x = v_P,y = 0`` with
    ``v_P = rdot + A (w x rbar)`` and ``rbar = (R cos xi, 0, -R sin xi)``.
    With the wheel upright the contact is at ``xi = pi/2``.

    >>> import sympy as sp
    >>> from scooter.toolkit.kinematics import Frame
    >>> from scooter.toolkit.newton_euler import RigidBody, inertia_tensor
    >>> x, z, xi, xd, zd, xid = sp.symbols('x z xi xd zd xid')
    >>> disc = RigidBody('disc', Frame.ground(), [x, 0, z], 1, inertia_tensor(1, 2, 1))
    >>> KnifeEdgeWheel(disc, 0.3, xi, [x, z, xi], [xd, zd, xid]).holonomic_constraints()
    [z - 0.3*sin(xi), -0.3*cos(xi)]

    Parameters
    ----------
    body : RigidBody
        The wheel (its CG is the wheel centre).
    R : sympy expression
        Wheel radius (m).
    xi : sympy symbol
        Contact coordinate (rad), a coordinate of the model.
    q, qd : sequences of sympy symbols
        Coordinates and speeds of the model (for the contact velocity).
    """

    def __init__(self, body, R, xi, q, qd):
        self.body, self.R, self.xi = body, R, xi
        self.q, self.qd = list(q), list(qd)

    @property
    def local_contact_point(self):
        """``rbar = (R cos xi, 0, -R sin xi)``: the contact point in wheel axes (m)."""
        return sp.Matrix([self.R * sp.cos(self.xi), 0, -self.R * sp.sin(self.xi)])

    @property
    def contact_point(self):
        """``r_P`` in global axes (m)."""
        return self.body.position + self.body.frame.to_global(
            rot_y(self.xi) * sp.Matrix([self.R, 0, 0]))

    @property
    def longitudinal_tangent(self):
        """``t_L = d r_P / d xi`` in global axes."""
        R, xi = self.R, self.xi
        return self.body.frame.to_global(sp.Matrix([-R * sp.sin(xi), 0, -R * sp.cos(xi)]))

    @property
    def contact_velocity(self):
        """``v_P = rdot + A (w x rbar)``: velocity of the wheel's material point at P."""
        rdot = self.body.position.jacobian(self.q) * sp.Matrix(self.qd)
        return rdot + self.body.frame.to_global(self.body.w.cross(self.local_contact_point))

    def holonomic_constraints(self):
        """``(r_P,z, t_L,z)``: touching the ground at the rim's lowest point."""
        return [self.contact_point[2], self.longitudinal_tangent[2]]

    def nonholonomic_constraints(self):
        """``(v_P,x, v_P,y)``: rolling without slip."""
        v = self.contact_velocity
        return [v[0], v[1]]
