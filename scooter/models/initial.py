"""Initial conditions: the position and velocity problems (book chapter 7).

*Position problem.* Fix the independent coordinates and solve the holonomic
constraints ``C(q, 0) = 0`` for the dependent ones with Newton's method
(``scipy.optimize.root``, Jacobian ``C_q`` restricted to the dependent columns).

*Velocity problem.* Fix the independent speeds and solve the constraint rows
``D qd + E = 0`` for the dependent ones by coordinate partitioning:
``D_d qd_d = -D_i qd_i - E``.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import root

from .model import (COORDINATES, SCOOTER_DEPENDENT_COORDINATES, SCOOTER_INDEPENDENT_SPEEDS,
                    SCOOTER_POSITION_GUESS)

__all__ = ["InitialConditionError", "solve_position", "solve_velocity",
           "SCOOTER_DEPENDENT_COORDINATES", "SCOOTER_POSITION_GUESS", "SCOOTER_INDEPENDENT_SPEEDS",
           "scooter_initial_state", "model_initial_state"]


class InitialConditionError(ValueError):
    """The position (or velocity) problem has no acceptable solution from the given data."""


def solve_position(backend, q_guess, dependent, p, u, t=0.0, tol=1e-13, max_iter=200):
    """Solve ``C(q, t) = 0`` for the coordinates with indices ``dependent`` (book section 7.1).

    ``q_guess`` holds the fixed independent values and the starting guess of the
    dependent ones. Raises :class:`InitialConditionError` when the iteration does
    not converge to ``|C| < 1e-10``.
    """
    dependent = list(dependent)
    q = np.array(q_guess, dtype=float)
    zero = np.zeros_like(q)

    def residual(x):
        q[dependent] = x
        C, D, *_ = backend.constraint_terms(t, q, zero, p, u)
        return C

    def jacobian(x):
        q[dependent] = x
        C, D, *_ = backend.constraint_terms(t, q, zero, p, u)
        return D[:backend.mh][:, dependent]

    if len(dependent) != backend.mh:
        raise ValueError(f"{len(dependent)} dependent coordinates for {backend.mh} holonomic "
                         "constraints: the position problem needs as many of each")
    x0 = q[dependent].copy()
    if not np.all(np.isfinite(x0)):
        raise InitialConditionError("the initial guess contains NaN or infinite values")
    with np.errstate(all="ignore"):
        sol = root(residual, x0, jac=jacobian, method="hybr", tol=tol,
                   options={"maxfev": max_iter * (len(x0) + 1)})
    q[dependent] = sol.x
    res = np.abs(residual(sol.x)).max() if np.all(np.isfinite(sol.x)) else np.inf
    if not np.isfinite(res) or res > 1e-10:
        raise InitialConditionError(
            f"the initial position problem did not converge (largest constraint residual "
            f"{res:.3g} after {sol.nfev} evaluations: {sol.message.strip()}); check the "
            "parameters and the fixed coordinates")
    return q.copy()


def solve_velocity(backend, q, qd_independent, independent, p, u, t=0.0):
    """Solve ``D_d qd_d = -D_i qd_i - E`` for the dependent speeds (book section 7.2).

    ``qd_independent`` gives the values of the speeds with indices ``independent``.
    """
    independent = list(independent)
    dependent = [i for i in range(backend.n) if i not in independent]
    zero = np.zeros(backend.n)
    _C, D, E, *_ = backend.constraint_terms(t, q, zero, p, u)
    if D.shape[0] != len(dependent):
        raise ValueError(f"{D.shape[0]} constraint rows for {len(dependent)} dependent speeds")
    Dd, Di = D[:, dependent], D[:, independent]
    rhs = -Di @ np.asarray(qd_independent, dtype=float) - E
    cond = np.linalg.cond(Dd)
    if not np.isfinite(cond) or cond > 1e12:
        raise InitialConditionError(f"the velocity problem is singular (condition number {cond:.3g})")
    qd = np.zeros(backend.n)
    qd[independent] = qd_independent
    qd[dependent] = np.linalg.solve(Dd, rhs)
    return qd


def model_initial_state(backend, p, coordinates=None, speeds=None, u=None, t=0.0):
    """``(q0, qd0)`` of any model from the data it hands down (book chapter 7).

    Parameters
    ----------
    backend : Backend
        Of a model with :class:`~scooter.toolkit.system.ModelData` (``model.data``).
    p : array
        Parameter vector (``model.parameters`` order).
    coordinates : dict, optional
        ``{name: value}`` of coordinates fixed at other values than the model's
        reference (the dependent ones are solved from ``C(q, t) = 0``; a value
        given for one of them is its starting guess).
    speeds : dict, optional
        ``{name: value}`` of the model's independent speeds (0 for those not given).
    u : array, optional
        Inputs at ``t`` (zeros by default).
    """
    model = backend.model
    data = model.data
    if data is None:
        raise ValueError(f"model {model.name!r} hands down no ModelData (model.data): give "
                         "the initial state (q0, qd0) yourself")
    names = [str(s) for s in model.q]
    for label, given, allowed in (("coordinates", coordinates or {}, names),
                                  ("speeds", speeds or {}, data.independent_speeds)):
        unknown = [k for k in given if k not in allowed]
        if unknown:
            raise ValueError(f"unknown {label} {unknown} for model {model.name!r}; allowed: "
                             f"{', '.join(allowed)}")
    q_guess = np.zeros(len(names))
    for name, value in {**data.reference, **(coordinates or {})}.items():
        q_guess[names.index(name)] = float(value)
    u = np.zeros(len(model.inputs)) if u is None else np.asarray(u, dtype=float)
    p = np.asarray(p, dtype=float)
    q0 = solve_position(backend, q_guess, [names.index(c) for c in data.dependent], p, u, t)
    independent = [names.index(c) for c in data.independent_speeds]
    qd_ind = np.array([float((speeds or {}).get(c, 0.0)) for c in data.independent_speeds])
    qd0 = solve_velocity(backend, q0, qd_ind, independent, p, u, t)
    return q0, qd0


def scooter_initial_state(backend, params, speed, u0, roll_rate=0.0):
    """``(q0, qd0)`` of the scooter rolling straight at ``speed`` (m/s) (book chapter 7).

    Position: ``x2 = y2 = psi2 = phi2 = theta62 = theta76 = delta = s43 = theta54 = 0``
    fixed, the other eight from the thesis guess; the contact must lie on the outer
    side of each tyre (``cos eta = +1``). Velocity: ``y2dot = phi2dot = 0``,
    ``theta54dot = v/(RF + eF)``, ``xi5dot = -v/(RF + eF)``, ``xi7dot = -v/(RR + eR)``;
    ``roll_rate`` (rad/s) sets ``phi2dot`` instead (the kick of book section 11.6).
    """
    idx = {c: i for i, c in enumerate(COORDINATES)}
    p = params.vector()
    q_guess = np.zeros(len(COORDINATES))
    dependent = [idx[c] for c in SCOOTER_DEPENDENT_COORDINATES]
    q_guess[dependent] = SCOOTER_POSITION_GUESS(params)
    q0 = solve_position(backend, q_guess, dependent, p, u0)
    for eta in ("eta5", "eta7"):
        if np.cos(q0[idx[eta]]) < 0.99:
            raise InitialConditionError(
                f"the position problem converged to the inner side of a tyre ({eta} = "
                f"{q0[idx[eta]]:.4f} rad, cos {eta} = {np.cos(q0[idx[eta]]):.3f}); the contact "
                "must be on the outer side (cos eta = +1)")
    positions = backend.body_positions(q0, p)
    for label, k in (("deck (body 2)", 0), ("front wheel centre (body 5)", 3),
                     ("rear wheel centre (body 7)", 5)):
        if positions[k, 2] <= 0.0:
            raise InitialConditionError(
                f"the initial position problem has no physical solution from the thesis guess: "
                f"it converged with the {label} below the ground (z = {positions[k, 2]:.4f} m); "
                "check the geometry parameters")
    rF = params.RF + params.eF
    rR = params.RR + params.eR
    independent = [idx[c] for c in SCOOTER_INDEPENDENT_SPEEDS]
    qd_ind = np.array([0.0, float(roll_rate), speed / rF, -speed / rF, -speed / rR])
    qd0 = solve_velocity(backend, q0, qd_ind, independent, p, u0)
    return q0, qd0
