"""The rolling disc of chapter 4, built with the toolkit (book section 4.3).

A thin uniform disc of mass ``m`` and radius ``R`` rolls without slipping on
the ground ``z = 0``. Coordinates of a free body, in this order::

    q = [x, y, z, psi, phi, theta]

``(x, y, z)`` is the centre, ``A = Rz(psi) Rx(phi) Ry(theta)`` (yaw, lean, spin
about the axle ``y``). The contact is the lowest point of the rim,
``rho = Rz(psi) Rx(phi) (0, 0, -R)``: one holonomic constraint
``C = z + rho_z = z - R cos(phi)`` and two nonholonomic ones, the horizontal
velocity of the disc's material point there,
``v_P = rdot + A (w x A^T rho)``. Three degrees of freedom of speed: yaw, lean
and spin rates. No inputs.

>>> disc_parameter_vector().tolist()
[2.0, 0.3, 9.81]
"""
from __future__ import annotations

import numpy as np
import sympy as sp

from ..toolkit.kinematics import Frame, rot_y
from ..toolkit.newton_euler import RigidBody, inertia_tensor
from ..toolkit.system import ModelData, MultibodySystem

__all__ = ["DISC_COORDINATES", "DISC_CONSTRAINTS", "DISC_PARAMETERS", "build_rolling_disc",
           "rolling_disc_model", "disc_parameter_vector", "disc_data"]

DISC_COORDINATES = ("x", "y", "z", "psi", "phi", "theta")
DISC_CONSTRAINTS = ("C", "vP_x", "vP_y")
#: name: (value, unit, meaning), the values of book section 4.3
DISC_PARAMETERS = {"m": (2.0, "kg", "mass"), "R": (0.3, "m", "radius"),
                   "g": (9.81, "m/s^2", "gravitational acceleration")}


def disc_parameter_vector(**changes) -> np.ndarray:
    """Parameter values ``[m, R, g]`` with ``changes`` (each must be a number > 0)."""
    values = {k: v[0] for k, v in DISC_PARAMETERS.items()}
    for name, value in changes.items():
        if name not in values:
            raise ValueError(f"unknown disc parameter {name!r}; known: m, R, g")
        if not (np.isfinite(float(value)) and float(value) > 0):
            raise ValueError(f"disc parameter {name} must be a finite number > 0, got {value!r}")
        values[name] = float(value)
    return np.array([values[k] for k in DISC_PARAMETERS], dtype=float)


def build_rolling_disc() -> MultibodySystem:
    """Assemble the rolling disc of book section 4.3 as a :class:`~.system.MultibodySystem`."""
    q = list(sp.symbols(DISC_COORDINATES))
    qd = list(sp.symbols([f"{c}_d" for c in DISC_COORDINATES]))
    t = sp.Symbol("t")
    m, R, g = sp.symbols("m R g")
    x, y, z, psi, phi, theta = q
    system = MultibodySystem("rolling-disc", q, qd, t, [m, R, g])
    lean = Frame.ground().chain([("z", psi), ("x", phi)], system.rates, "A_lean")
    frame = lean.chain([("y", theta)], system.rates, "A")
    r = sp.Matrix([x, y, z])
    disc = system.add_body(RigidBody("disc", frame, r, m,
                                     inertia_tensor(m * R**2 / 4, m * R**2 / 2, m * R**2 / 4)))
    system.add_gravity(g)
    rho = lean.to_global([0, 0, -R])
    rho_local = rot_y(theta).T * sp.Matrix([0, 0, -R])      # A^T rho
    v_P = r.jacobian(q) * sp.Matrix(qd) + frame.to_global(disc.w.cross(rho_local))
    system.add_holonomic_constraint("C", (r + rho)[2])
    system.add_nonholonomic_constraint("vP_x", v_P[0])
    system.add_nonholonomic_constraint("vP_y", v_P[1])
    system.add_point("contact", r + rho)
    return system


def disc_data() -> ModelData:
    """What the disc hands down: ``z`` from ``C = 0``; yaw, lean and spin rates given."""
    m, R, g = disc_parameter_vector()
    return ModelData(parameter_values=(m, R, g), reference={"z": R}, dependent=("z",),
                     independent_speeds=("psi", "phi", "theta"), roll="phi",
                     roll_label="lean",
                     normal_forces=(("C", -1.0, "disc"),), weight=m * g)


def rolling_disc_model(use_cache: bool = True, progress: bool = False):
    """The derived rolling disc (a :class:`~.system.DerivedModel`), cached on disk."""
    model = build_rolling_disc().derive(use_cache=use_cache, progress=progress)
    model.data = disc_data()
    return model
