"""The linear model with its input: ``x' = A x + B T_delta`` (book section 11.2).

Chapter 9's linearisation (:mod:`scooter.analysis.stability.linearisation`)
extended with the input matrix ``B = df/dT_delta``, by the same complex step as
``A``; the benchmark's published matrices give the same pair; and the linear
closed-loop response that a nonlinear run is checked against. Each state space
is cached on disk by content (:mod:`scooter.analysis.result_cache`), as chapter 9's
linearisations are: the speed sweeps of chapter 11 compute each point once.
"""
from __future__ import annotations

import dataclasses
import json
import threading
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from ..result_cache import cached

__all__ = ["LATERAL_STATES", "StateSpace", "state_space", "published_benchmark_state_space",
           "linear_response"]

#: The lateral states of each model: roll, steer and their rates.
LATERAL_STATES = {"scooter": ("phi2", "delta", "phi2_d", "delta_d"),
                  "benchmark-bicycle": ("phi", "delta", "phi_d", "delta_d")}
_EQS: dict = {}
_EQS_LOCK = threading.Lock()


@dataclass
class StateSpace:
    """``x' = A x + B u`` about upright straight running (book section 11.2).

    ``states`` names the rows of ``A`` (k x k) and ``B`` (k x 1, the steer
    torque); ``speed`` in m/s.
    """

    model: str
    speed: float
    states: tuple
    A: np.ndarray
    B: np.ndarray

    @property
    def eigenvalues(self):
        return np.linalg.eigvals(self.A)


def _equations(model, params):
    from ..stability import linearisation
    key = (model, json.dumps(params, sort_keys=True, default=str) if params else "")
    with _EQS_LOCK:                      # threads share one (stateless) ReducedEquations
        if key not in _EQS:
            _EQS[key] = linearisation._equations(model, params, False)
        return _EQS[key]


def state_space(model="scooter", speed=5.0, params=None, states=None, *,
                use_cache=True) -> StateSpace:
    """Linearised lateral dynamics with the steer-torque input (book section 11.2).

    ``A`` is chapter 9's state matrix (:func:`scooter.analysis.stability.linearise`);
    ``B = df/dT_delta`` by the complex step ``Im f(x0, i h) / h``. ``states``
    (default :data:`LATERAL_STATES`) may add the ignorable heading and lateral
    position (``psi2``, ``y2`` for the scooter) for the outer loops: their rows
    of the full state matrix are kept, and their columns feed nothing back.
    ``use_cache``: read and write the result in the package's cache (keyed by the
    package's sources, the parameter values, the speed and the states).
    """
    from ..stability.steady_running import STEADY_RUNNING, _parameters
    if not (use_cache and isinstance(model, str) and model in STEADY_RUNNING):
        return _state_space(model, speed, params, states)
    from ..stability.linearisation import cache_parts
    parts = cache_parts(model, speed, _parameters(model, params)[0]) + [
        list(states or LATERAL_STATES[model])]
    return cached("state-space", parts, lambda: _state_space(model, speed, params, states),
                  encode=dataclasses.asdict,
                  decode=lambda d: StateSpace(**{**d, "states": tuple(d["states"])}))


def _state_space(model, speed, params, states):
    from ..stability import H_STEP, linearise
    eqs = _equations(model, params)
    _mdl, _values, _spec, red = eqs
    lin = linearise(model, float(speed), params, _equations_cache=eqs)
    names = list(red.state_names)
    states = tuple(states or LATERAL_STATES[model])
    x0 = red.reference(float(speed))
    inputs = [str(s) for s in red.fun.model.inputs]
    u = np.zeros(len(inputs), dtype=complex)
    u[inputs.index("T_delta")] = 1j * H_STEP
    b_full = red.rhs(x0.astype(complex), u_in=u).imag / H_STEP   # nothing shared is changed
    rows = [names.index(s) for s in states]
    A = lin.A_full[np.ix_(rows, rows)]
    B = b_full[rows].reshape(-1, 1)
    return StateSpace(model=model, speed=float(speed), states=states, A=A, B=B)


def published_benchmark_state_space(speed, reference=None) -> StateSpace:
    """``A, B`` from the benchmark's published ``M, C1, K0, K2`` (book section 11.2).

    ``M q'' + v C1 q' + (g K0 + v^2 K2) q = (T_phi, T_delta)`` with
    ``q = (phi, delta)`` and ``g = 9.81 m/s^2``, so
    ``A = [[0, I], [-M^-1 K, -M^-1 v C1]]`` and ``B = [0; M^-1 (0, 1)]``.
    """
    from ...models.bicycle import BENCHMARK_REFERENCE
    ref = reference or BENCHMARK_REFERENCE
    M, C1, K0, K2 = (np.asarray(ref[k], dtype=float) for k in ("M", "C1", "K0", "K2"))
    v = float(speed)
    Minv = np.linalg.inv(M)
    K = 9.81 * K0 + v * v * K2
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ K, -v * Minv @ C1]])
    B = np.concatenate([np.zeros(2), Minv @ np.array([0.0, 1.0])]).reshape(-1, 1)
    return StateSpace("benchmark-bicycle (published)", v, LATERAL_STATES["benchmark-bicycle"],
                      A, B)


def linear_response(ss: StateSpace, K, x0, t):
    """``x(t) = expm((A - B K) t) x0`` at the times ``t`` ((N, k))."""
    Acl = ss.A - ss.B @ np.atleast_2d(K)
    return np.array([expm(Acl * tk) @ x0 for tk in t])
