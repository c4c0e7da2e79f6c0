"""Rigid-body kinematics: rotations, angular velocity and the Jacobians ``H, h, G, g``.

Book chapter 2 (*Rigid-body kinematics*). Every function here works on sympy
expressions; the numerical backends receive what these functions produce.

Notation (the thesis' and the book's):

* ``A`` -- rotation matrix of a body, local to global: ``r_global = A r_local``.
* ``W = A^T dA/dt`` -- skew-symmetric matrix of the *local* angular velocity;
  ``w = (W[2,1], W[0,2], W[1,0])``.
* ``H = dr/dq`` (3 x n) and ``h = dH/dt``, so that ``a = H qdd + h qd``.
* ``G = dw/dqd`` (3 x n) and ``g = dG/dt``, so that ``alpha = G qdd + g qd``.
"""
from __future__ import annotations

import sympy as sp

__all__ = [
    "rot_x",
    "rot_y",
    "rot_z",
    "elementary_rotation",
    "skew",
    "unskew",
    "time_derivative",
    "angular_velocity_from_rotation",
    "Frame",
    "position_jacobian",
    "velocity_jacobian_rate",
    "angular_velocity_jacobian",
    "convective_term",
]


def rot_x(angle):
    """Elementary rotation about the x axis (book section 2.1).

    >>> import sympy as sp
    >>> rot_x(sp.pi/2) * sp.Matrix([0, 1, 0])
    Matrix([
    [0],
    [0],
    [1]])
    """
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(angle):
    """Elementary rotation about the y axis (book section 2.1).

    >>> import sympy as sp
    >>> rot_y(sp.pi/2) * sp.Matrix([0, 0, 1])
    Matrix([
    [1],
    [0],
    [0]])
    """
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(angle):
    """Elementary rotation about the z axis (book section 2.1).

    >>> import sympy as sp
    >>> rot_z(sp.pi/2) * sp.Matrix([1, 0, 0])
    Matrix([
    [0],
    [1],
    [0]])
    """
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


_ROTATIONS = {"x": rot_x, "y": rot_y, "z": rot_z}
_AXES = {"x": sp.Matrix([1, 0, 0]), "y": sp.Matrix([0, 1, 0]), "z": sp.Matrix([0, 0, 1])}


def elementary_rotation(axis: str, angle):
    """``rot_x``, ``rot_y`` or ``rot_z`` chosen by ``axis`` in ``{'x', 'y', 'z'}``."""
    try:
        return _ROTATIONS[axis](angle)
    except KeyError:
        raise ValueError(f"axis must be one of 'x', 'y', 'z', got {axis!r}") from None


def skew(v):
    """Skew-symmetric matrix ``[v]x`` with ``skew(v) u = v x u`` (book section 2.2)."""
    v = sp.Matrix(v)
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def unskew(W):
    """Vector of a skew-symmetric matrix: ``(W[2,1], W[0,2], W[1,0])`` (book section 2.2)."""
    return sp.Matrix([W[2, 1], W[0, 2], W[1, 0]])


def time_derivative(expr, q, qd, t=None):
    """Total time derivative ``d/dt expr = d expr/dq qd (+ d expr/dt)``.

    ``expr`` is a sympy expression or matrix in the coordinates ``q`` (and time
    ``t`` if given); ``qd`` are the symbols of the coordinate rates.
    """
    expr = sp.sympify(expr)
    out = sp.zeros(*expr.shape) if isinstance(expr, sp.MatrixBase) else sp.Integer(0)
    for qi, qdi in zip(q, qd):
        out = out + sp.diff(expr, qi) * qdi
    if t is not None:
        out = out + sp.diff(expr, t)
    return out


def angular_velocity_from_rotation(A, q, qd, t=None):
    """Local angular velocity ``w`` from ``W = A^T dA/dt`` (book section 2.2).

    This is the definition, applied literally; it is exact for any rotation
    matrix but produces large expressions for long rotation chains. The class
    :class:`Frame` gives the same vector for chains of elementary rotations
    without expanding ``A^T dA/dt``.

    >>> import sympy as sp
    >>> a, ad = sp.symbols('a ad')
    >>> sp.simplify(angular_velocity_from_rotation(rot_z(a), [a], [ad])).T
    Matrix([[0, 0, ad]])
    """
    A = sp.Matrix(A)
    W = A.T * time_derivative(A, q, qd, t)
    return unskew(W)


class Frame:
    """A body-fixed frame reached from the ground by a chain of elementary rotations.

    Book section 2.2. ``A`` is the rotation matrix (local to global) and ``w``
    the angular velocity in local components, built link by link with

    .. math:: w_{child} = R^T w_{parent} + e_{axis} \\dot\\theta,

    which is ``A^T dA/dt`` evaluated through the chain rule (the book shows that
    the two agree). Angles may be coordinates (then their rates come from
    ``rates``) or constants (parameters, zero rate).

    >>> import sympy as sp
    >>> psi, theta, psid, thetad = sp.symbols('psi theta psid thetad')
    >>> rates = {psi: psid, theta: thetad}
    >>> deck = Frame.ground().rotated('z', psi, rates).rotated('y', theta, rates)
    >>> deck.w.T
    Matrix([[-psid*sin(theta), thetad, psid*cos(theta)]])
    """

    def __init__(self, A, w, name: str = "", rotations=()):
        self.A = sp.Matrix(A)
        self.w = sp.Matrix(w)
        self.name = name
        self.rotations = tuple(rotations)

    @classmethod
    def ground(cls):
        """The inertial frame: ``A = I``, ``w = 0``."""
        return cls(sp.eye(3), sp.zeros(3, 1), "ground")

    def to_global(self, v):
        """``A v`` evaluated one elementary rotation at a time, right to left.

        Gives the same vector as ``self.A * v`` with far smaller expressions for
        long chains, because no 3 x 3 product is ever expanded.
        """
        v = sp.Matrix(v)
        for axis, angle in reversed(self.rotations):
            v = elementary_rotation(axis, angle) * v
        return v

    def rotated(self, axis: str, angle, rates=None, name: str = ""):
        """The frame obtained by a further rotation ``angle`` about local ``axis``.

        ``rates`` maps coordinate symbols to their rate symbols; the rate of the
        angle is ``d angle/dt`` through that map (zero for constant angles).
        """
        R = elementary_rotation(axis, angle)
        rate = sp.Integer(0)
        for sym in sp.sympify(angle).free_symbols:
            if rates and sym in rates:
                rate += sp.diff(angle, sym) * rates[sym]
        w = R.T * self.w + _AXES[axis] * rate
        return Frame(self.A * R, w, name, self.rotations + ((axis, angle),))

    def chain(self, rotations, rates=None, name: str = ""):
        """Apply several ``(axis, angle)`` rotations in order."""
        frame = self
        for axis, angle in rotations:
            frame = frame.rotated(axis, angle, rates)
        frame.name = name
        return frame

    def __repr__(self):
        return f"Frame({self.name!r})"


def position_jacobian(r, q):
    """``H = dr/dq`` (3 x n) of a point position ``r(q)`` (book section 2.4)."""
    return sp.Matrix(r).jacobian(list(q))


def angular_velocity_jacobian(w, qd):
    """``G = dw/dqd`` (3 x n) of a local angular velocity linear in ``qd`` (book section 2.3)."""
    return sp.Matrix(w).jacobian(list(qd))


def velocity_jacobian_rate(J, q, qd, t=None):
    """``h = dH/dt`` or ``g = dG/dt``: the time derivative of a Jacobian (sections 2.3, 2.4).

    Shown in the book on small examples; large models use :func:`convective_term`,
    which gives ``h qd`` directly and much more cheaply.
    """
    return time_derivative(sp.Matrix(J), q, qd, t)


def convective_term(v, q, qd, t=None):
    """``h qd = d(H qd)/dq qd``: the velocity-dependent part of an acceleration.

    For a velocity ``v = H(q) qd`` (or ``w = G(q) qd``) the acceleration is
    ``H qdd + h qd`` and ``h qd = (d v / d q) qd`` (``+ d v/dt`` when ``v``
    depends on time explicitly). Computing the product directly avoids forming
    the 3 x n x n tensor ``dH/dq`` (book section 2.4).
    """
    v = sp.Matrix(v)
    out = v.jacobian(list(q)) * sp.Matrix(list(qd))
    if t is not None:
        out = out + sp.diff(v, t)
    return out
