"""Steer-torque balance control: the rider who keeps it upright (book chapter 11).

The rider acts through one input, the steer torque ``T_delta`` between the
deck and the stem (the benchmark bicycle's second input; a generalised force
on ``delta``, see :mod:`scooter.models.model`). This module

1. extends chapter 9's linearisation with the input matrix: about upright
   straight running at speed ``v`` the lateral states
   ``x = (phi, delta, phidot, deltadot)`` obey ``x' = A x + B T_delta``, with
   ``B = df/dT_delta`` by the same complex step as ``A`` (section 11.2);
2. designs controllers on it: the linear-quadratic regulator
   ``T_delta = -K x`` with ``K = R^-1 B^T P`` and ``P`` from the continuous
   algebraic Riccati equation (weights ``Q``, ``R``, :data:`LQR_WEIGHTS`), and
   the roll-rate rule ``T_delta = k s phidot`` that steers into the fall
   (section 11.1; ``s`` = :data:`ROLL_STEER_SIGN` makes ``k > 0`` steer towards
   the side the vehicle falls to in either model's sign convention);
3. runs them inside the integration: a :class:`StateFeedback` maps
   ``(t, q, qd)`` to the input vector -- saturated linear feedback
   ``T = sat(T_ff - K(v) (y_sel - r(t)), T_max)`` with the gains ``K(v)``
   interpolated in a table over the forward speed ``v`` (gain scheduling), and
   references ``r(t) = a + b t + c s(t)`` (``s`` a smooth step) for the outer
   loops of the lane change and the turn. The same numbers, packed by
   :meth:`StateFeedback.compiled`, drive the numba backend's kernel
   ``controlled_inputs`` without leaving machine code.

Sign conventions. The benchmark bicycle leans and steers to the right for
positive ``phi`` and ``delta``. The scooter's ``phi2 > 0`` leans it to the
right (x forward, y left, z up) but ``delta > 0`` steers it to the left, so
steering into a fall to the right needs ``delta < 0``: ``s = -1``.

>>> design = lqr_design("benchmark-bicycle", [5.0])
>>> bool(design.closed_loop.real.max() < 0)
True
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm, solve_continuous_are

__all__ = ["LATERAL_STATES", "ROLL_STEER_SIGN", "LQR_WEIGHTS", "DEFAULT_TORQUE_LIMIT",
           "DEFAULT_ROLL_RATE_GAIN", "CONTROLLERS", "DESIGNS", "StateSpace", "state_space",
           "published_benchmark_state_space", "lqr_gain", "roll_rate_gain", "ControlDesign",
           "lqr_design", "roll_rate_design", "design", "lowest_stabilised_speed",
           "controllability", "uncontrollable_speeds", "stabilising_roll_rate_gains",
           "linear_response", "plot_closed_loop", "steady_turn", "Controller", "StateFeedback",
           "make_controller", "smooth_step", "matrix_pencil_rates", "add_arguments", "run"]

#: The lateral states of each model: roll, steer and their rates.
LATERAL_STATES = {"scooter": ("phi2", "delta", "phi2_d", "delta_d"),
                  "benchmark-bicycle": ("phi", "delta", "phi_d", "delta_d")}
#: ``s`` in the roll-rate rule ``T_delta = k s phidot`` (see the module docstring).
ROLL_STEER_SIGN = {"scooter": -1.0, "benchmark-bicycle": 1.0}
#: Default LQR weights by model, ``Q = diag(...)`` over :data:`LATERAL_STATES`
#: (rad, rad, rad/s, rad/s) and ``R`` (N m). The benchmark: ``Q = I, R = 1``, the
#: validation's choice. The scooter: Bryson's rule, ``Q_ii = 1 / x_i,max^2`` and
#: ``R = 1 / T_max^2`` with a roll of 0.1 rad, a steer of 1 rad, rates of 1 rad/s
#: and the 10 N m torque limit as the largest acceptable values (book section 11.3).
LQR_WEIGHTS = {"benchmark-bicycle": {"Q": (1.0, 1.0, 1.0, 1.0), "R": 1.0},
               "scooter": {"Q": (100.0, 1.0, 1.0, 1.0), "R": 0.01}}
DEFAULT_TORQUE_LIMIT = 10.0      # N m
#: Default roll-rate gains ``k`` (N m s/rad).
DEFAULT_ROLL_RATE_GAIN = {"benchmark-bicycle": 50.0, "scooter": 50.0}
CONTROLLERS = ("none", "lqr", "roll-rate")
DESIGNS = ("lqr", "roll-rate")
_SCHEDULE_SPEEDS = np.arange(0.5, 15.01, 0.5)   # m/s, gain table when the speed changes
_EQS: dict = {}


# -- the linear model with its input ------------------------------------------------------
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
    from .stability import linearisation
    key = (model, json.dumps(params, sort_keys=True, default=str) if params else "")
    if key not in _EQS:
        _EQS[key] = linearisation._equations(model, params, False)
    return _EQS[key]


def state_space(model="scooter", speed=5.0, params=None, states=None) -> StateSpace:
    """Linearised lateral dynamics with the steer-torque input (book section 11.2).

    ``A`` is chapter 9's state matrix (:func:`scooter.analysis.stability.linearise`);
    ``B = df/dT_delta`` by the complex step ``Im f(x0, i h) / h``. ``states``
    (default :data:`LATERAL_STATES`) may add the ignorable heading and lateral
    position (``psi2``, ``y2`` for the scooter) for the outer loops: their rows
    of the full state matrix are kept, and their columns feed nothing back.
    """
    from .stability import H_STEP, linearise
    eqs = _equations(model, params)
    _mdl, _values, _spec, red = eqs
    lin = linearise(model, float(speed), params, _equations_cache=eqs)
    names = list(red.state_names)
    states = tuple(states or LATERAL_STATES[model])
    x0 = red.reference(float(speed))
    inputs = [str(s) for s in red.fun.model.inputs]
    u_save = red.u_in
    try:
        u = np.zeros(len(inputs), dtype=complex)
        u[inputs.index("T_delta")] = 1j * H_STEP
        red.u_in = u
        b_full = red.rhs(x0.astype(complex)).imag / H_STEP
    finally:
        red.u_in = u_save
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
    from ..models.bicycle import BENCHMARK_REFERENCE
    ref = reference or BENCHMARK_REFERENCE
    M, C1, K0, K2 = (np.asarray(ref[k], dtype=float) for k in ("M", "C1", "K0", "K2"))
    v = float(speed)
    Minv = np.linalg.inv(M)
    K = 9.81 * K0 + v * v * K2
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ K, -v * Minv @ C1]])
    B = np.concatenate([np.zeros(2), Minv @ np.array([0.0, 1.0])]).reshape(-1, 1)
    return StateSpace("benchmark-bicycle (published)", v, LATERAL_STATES["benchmark-bicycle"],
                      A, B)


# -- designs ------------------------------------------------------------------------------
def lqr_gain(A, B, Q, R):
    """The LQR gain ``K = R^-1 B^T P`` (book section 11.3).

    ``P`` solves ``A^T P + P A - P B R^-1 B^T P + Q = 0``; ``T = -K x`` minimises
    ``integral (x^T Q x + T^T R T) dt``. Shapes: ``A (k, k)``, ``B (k, n_u)``,
    ``Q (k, k)``, ``R (n_u, n_u)``; returns ``K (n_u, k)``.

    >>> K = lqr_gain(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
    ...              np.eye(2), np.eye(1))
    >>> np.round(K, 6).tolist()
    [[1.0, 1.732051]]
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    Q, R = np.atleast_2d(np.asarray(Q, float)), np.atleast_2d(np.asarray(R, float))
    P = solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def roll_rate_gain(model, k, states=None):
    """``K`` (1 x n) of the roll-rate rule ``T_delta = k s phidot = -K x`` (book section 11.1)."""
    states = tuple(states or LATERAL_STATES[model])
    K = np.zeros((1, len(states)))
    K[0, states.index(LATERAL_STATES[model][2])] = -ROLL_STEER_SIGN[model] * float(k)
    return K


def _weights(model, Q, R, states):
    n = len(states)
    if Q is None:
        Q = np.diag(LQR_WEIGHTS[model]["Q"] + (1.0,) * (n - 4))
    Q = np.asarray(Q, dtype=float)
    if Q.ndim == 1:
        Q = np.diag(Q)
    if Q.shape != (n, n) or not np.all(np.isfinite(Q)):
        raise ValueError(f"LQR weight Q must be {n} x {n} (or {n} diagonal entries), got "
                         f"shape {Q.shape}")
    if np.any(np.linalg.eigvalsh((Q + Q.T) / 2) < -1e-12):
        raise ValueError("LQR weight Q must be positive semi-definite")
    R = np.atleast_2d(np.asarray(LQR_WEIGHTS[model]["R"] if R is None else R, dtype=float))
    if R.shape != (1, 1) or not (R[0, 0] > 0 and math.isfinite(R[0, 0])):
        raise ValueError(f"LQR weight R must be one number > 0, got {R.ravel().tolist()}")
    return Q, R


@dataclass
class ControlDesign:
    """Open- and closed-loop eigenvalues versus speed for one design (book section 11.4).

    ``speeds (N)``, ``open_loop`` and ``closed_loop`` ``(N, k)`` complex
    eigenvalues (sorted by decreasing real part), ``gains (N, 1, k)`` with
    ``T_delta = -K x``; ``failed`` lists speeds where no LQR gain exists (the
    pair ``(A, B)`` not stabilisable there; their rows are NaN).
    """

    model: str
    design: str
    speeds: np.ndarray
    states: tuple
    open_loop: np.ndarray
    closed_loop: np.ndarray
    gains: np.ndarray
    weights: dict = field(default_factory=dict)
    failed: list = field(default_factory=list)

    @property
    def stable(self):
        """``(N,)`` bools: every closed-loop eigenvalue in the left half-plane."""
        return np.nan_to_num(self.closed_loop.real, nan=1.0).max(axis=1) < 0

    def lowest_stabilised_speed(self):
        """The lowest speed of the grid at which the closed loop is stable (None if none)."""
        return lowest_stabilised_speed(self.speeds, self.closed_loop)

    def refined_ranges(self, params=None, xtol=1e-10):
        """:meth:`stable_ranges` with each inner edge refined by Brent's method (m/s).

        The edge is where the largest closed-loop real part crosses zero between
        two grid speeds; an edge at the end of the grid is kept as it is.
        """
        from scipy.optimize import brentq

        def margin(v):
            return float(np.max(_closed_loop(self, v, params).real))
        out = []
        v = self.speeds
        for a, b in self.stable_ranges():
            ia, ib = int(np.searchsorted(v, a)), int(np.searchsorted(v, b))
            lo = a if ia == 0 else brentq(margin, v[ia - 1], a, xtol=xtol)
            hi = b if ib == len(v) - 1 else brentq(margin, b, v[ib + 1], xtol=xtol)
            out.append((float(lo), float(hi)))
        return out

    def stable_ranges(self):
        """Speed intervals ``(v_low, v_high)`` of the grid where the closed loop is stable."""
        out, start = [], None
        for v, ok in zip(self.speeds, self.stable):
            if ok and start is None:
                start = v
            if not ok and start is not None:
                out.append((float(start), float(prev)))
                start = None
            prev = v
        if start is not None:
            out.append((float(start), float(self.speeds[-1])))
        return out

    @property
    def meta(self):
        return {"model": self.model, "design": self.design, "states": list(self.states),
                "weights": self.weights,
                "lowest_stabilised_speed": self.lowest_stabilised_speed(),
                "stable_ranges": self.stable_ranges(), "failed_speeds": self.failed}

    def save_npz(self, path):
        """Write ``speeds, open_loop, closed_loop, gains, states, meta`` (JSON), atomically."""
        from ..toolkit.atomic import atomic_path
        with atomic_path(path) as tmp:
            np.savez_compressed(tmp, speeds=self.speeds, open_loop=self.open_loop,
                                closed_loop=self.closed_loop, gains=self.gains,
                                states=np.array(self.states), meta=json.dumps(self.meta))

    def summary(self):
        low = self.lowest_stabilised_speed()
        w = dict(self.weights)
        if "Q" in w:
            Q = np.asarray(w.pop("Q"))
            w["Q"] = f"diag{tuple(np.diag(Q).tolist())}" if np.count_nonzero(
                Q - np.diag(np.diag(Q))) == 0 else Q.tolist()
        text = ", ".join(f"{k} = {v}" for k, v in w.items())
        lines = [f"model {self.model}, design {self.design}, {len(self.speeds)} speeds from "
                 f"{self.speeds.min():g} to {self.speeds.max():g} m/s",
                 f"  weights: {text}",
                 "  closed loop stable for " + (", ".join(
                     f"{a:g}-{b:g} m/s" for a, b in self.stable_ranges()) or "no speed"),
                 "  lowest stabilised speed: "
                 + (f"{low:g} m/s" if low is not None else "none")]
        return "\n".join(lines)


def _sorted(lam):
    lam = np.asarray(lam, dtype=complex)
    return lam[np.lexsort((-lam.imag, -lam.real))]


def lowest_stabilised_speed(speeds, closed_loop):
    """The smallest grid speed at which every closed-loop eigenvalue has a negative real part.

    None when no speed of the grid is stable.
    """
    ok = np.nan_to_num(np.asarray(closed_loop).real, nan=1.0).max(axis=1) < 0
    return float(np.asarray(speeds)[ok][0]) if ok.any() else None


def _closed_loop(result, v, params=None):
    """Closed-loop eigenvalues of ``result``'s design at one speed ``v`` (m/s)."""
    published = result.weights.get("published", False)
    if published:
        ss = published_benchmark_state_space(v)
    else:
        ss = state_space(result.model, v, params, result.states)
    if result.design == "lqr":
        K = lqr_gain(ss.A, ss.B, np.array(result.weights["Q"]), result.weights["R"])
    else:
        K = roll_rate_gain(result.model, result.weights["k"], result.states)
    return np.linalg.eigvals(ss.A - ss.B @ K)


def design(model="scooter", speeds=(5.0,), kind="lqr", *, gain=None, Q=None, R=None,
           params=None, states=None, published=False) -> ControlDesign:
    """Gains and closed-loop eigenvalues over ``speeds`` for ``kind`` in :data:`DESIGNS`.

    ``published=True`` (benchmark only) uses :func:`published_benchmark_state_space`
    instead of the toolkit's linearisation.
    """
    if kind not in DESIGNS:
        raise ValueError(f"unknown design {kind!r}; choose one of: {', '.join(DESIGNS)}")
    from .stability import MODEL_NAMES
    if model not in MODEL_NAMES:
        raise ValueError(f"unknown model {model!r}; choose one of: {', '.join(MODEL_NAMES)}")
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    states = tuple(states or LATERAL_STATES[model])
    if kind == "lqr":
        Qm, Rm = _weights(model, Q, R, states)
        weights = {"Q": Qm.tolist(), "R": float(Rm[0, 0])}
    else:
        k = DEFAULT_ROLL_RATE_GAIN[model] if gain is None else float(gain)
        if not math.isfinite(k):
            raise ValueError(f"roll-rate gain must be a finite number, got {gain!r}")
        weights = {"k": k, "sign": ROLL_STEER_SIGN[model]}
    if published:
        weights["published"] = True
    n = len(states)
    ol = np.full((len(speeds), n), np.nan, dtype=complex)
    cl = np.full((len(speeds), n), np.nan, dtype=complex)
    gains = np.full((len(speeds), 1, n), np.nan)
    failed = []
    for j, v in enumerate(speeds):
        if published:
            ss = published_benchmark_state_space(v)
        else:
            ss = state_space(model, v, params, states)
        ol[j] = _sorted(ss.eigenvalues)
        if kind == "lqr":
            try:
                K = lqr_gain(ss.A, ss.B, Qm, Rm)
            except (np.linalg.LinAlgError, ValueError):
                failed.append(float(v))
                continue
        else:
            K = roll_rate_gain(model, k, states)
        gains[j] = K
        cl[j] = _sorted(np.linalg.eigvals(ss.A - ss.B @ K))
    return ControlDesign(model=model, design=kind, speeds=speeds, states=states, open_loop=ol,
                         closed_loop=cl, gains=gains, weights=weights, failed=failed)


def lqr_design(model="scooter", speeds=(5.0,), Q=None, R=None, **kw) -> ControlDesign:
    """:func:`design` with ``kind="lqr"``."""
    return design(model, speeds, "lqr", Q=Q, R=R, **kw)


def roll_rate_design(model="scooter", speeds=(5.0,), gain=None, **kw) -> ControlDesign:
    """:func:`design` with ``kind="roll-rate"``."""
    return design(model, speeds, "roll-rate", gain=gain, **kw)


def controllability(ss: StateSpace):
    """How well the steer torque reaches each mode (Popov-Belevitch-Hautus test).

    For each eigenvalue ``lambda_i`` of ``A`` with left eigenvector ``w_i``,
    ``|w_i^H B| / (|w_i| |B|)``; a mode with zero is uncontrollable. Returns
    ``(eigenvalues, measures)``, the smallest measure is the pair's margin.
    """
    lam, W = np.linalg.eig(ss.A.T)
    b = ss.B[:, 0]
    m = np.abs(W.conj().T @ b) / (np.linalg.norm(W, axis=0) * np.linalg.norm(b))
    return lam, m


def uncontrollable_speeds(model="benchmark-bicycle", v_max=10.0, step=0.05, published=False,
                          params=None, tol=1e-8):
    """Speeds in ``[0, v_max]`` where one mode cannot be reached by the steer torque.

    The smallest :func:`controllability` measure is scanned on a grid of
    ``step`` m/s, each local minimum is refined (bounded Brent minimisation) and
    kept when the measure falls below ``tol``. Returns a list of
    ``(speed m/s, eigenvalue 1/s)`` of the unreachable mode (book section 11.2).
    """
    from scipy.optimize import minimize_scalar

    def ss_at(v):
        return (published_benchmark_state_space(v) if published
                else state_space(model, v, params))

    def measure(v):
        return float(controllability(ss_at(v))[1].min())
    v = np.arange(0.0, v_max + step / 2, step)
    m = np.array([measure(x) for x in v])
    out = []
    for j in range(len(v)):
        left = m[j - 1] if j > 0 else np.inf
        right = m[j + 1] if j + 1 < len(v) else np.inf
        if m[j] <= left and m[j] <= right:
            lo, hi = v[max(j - 1, 0)], v[min(j + 1, len(v) - 1)]
            r = minimize_scalar(measure, bounds=(lo, hi), method="bounded",
                                options={"xatol": 1e-12})
            if r.fun < tol:
                lam, mm = controllability(ss_at(r.x))
                out.append((float(r.x), complex(lam[int(np.argmin(mm))])))
    return out


def stabilising_roll_rate_gains(model="benchmark-bicycle", speed=3.0, k_max=500.0, n=501,
                                published=False, params=None):
    """Intervals of the roll-rate gain ``k`` (N m s/rad) that stabilise ``model`` at ``speed``.

    Scans ``k`` over ``[0, k_max]`` and refines each edge with Brent's method on
    the largest closed-loop real part (the reference computation of the
    chapter's first exercise).
    """
    from scipy.optimize import brentq
    ss = (published_benchmark_state_space(speed) if published
          else state_space(model, speed, params))

    def margin(k):
        return float(np.linalg.eigvals(ss.A - ss.B @ roll_rate_gain(model, k)).real.max())
    ks = np.linspace(0.0, k_max, n)
    ok = np.array([margin(k) < 0 for k in ks])
    out, j = [], 0
    while j < n:
        if ok[j]:
            i = j
            while j + 1 < n and ok[j + 1]:
                j += 1
            lo = ks[i] if i == 0 else brentq(margin, ks[i - 1], ks[i], xtol=1e-10)
            hi = ks[j] if j == n - 1 else brentq(margin, ks[j], ks[j + 1], xtol=1e-10)
            out.append((float(lo), float(hi)))
        j += 1
    return out


# -- steady turning -----------------------------------------------------------------------
def steady_turn(model="scooter", speed=5.0, radius=10.0, params=None):
    """Lean, steer and steer torque of a steady turn from the linear model (section 11.6).

    With ``phidot = deltadot = 0`` the two acceleration rows of the lateral
    model and the heading rate ``psidot = v / radius`` (positive: to the left)
    give three linear equations for ``(phi, delta, T_delta)``. Returns a dict
    with those (rad, rad, N m) and the heading rate (rad/s).
    """
    heading = {"scooter": "psi2", "benchmark-bicycle": "psi"}[model]
    lat = LATERAL_STATES[model]
    ss = state_space(model, speed, params, lat[:2] + (heading,) + lat[2:])
    r = float(speed) / float(radius)
    # rows: phi_dd, delta_dd (indices 3, 4) and psi_d (index 2); unknowns phi, delta, T
    rows = [3, 4, 2]
    Msys = np.column_stack([ss.A[rows][:, 0], ss.A[rows][:, 1], ss.B[rows, 0]])
    sol = np.linalg.solve(Msys, np.array([0.0, 0.0, r]))
    return {"phi": float(sol[0]), "delta": float(sol[1]), "T_delta": float(sol[2]),
            "yaw_rate": r}


# -- controllers evaluated in the integration ---------------------------------------------
def smooth_step(x):
    """``s(x) = 10 x^3 - 15 x^4 + 6 x^5`` on [0, 1], 0 before, 1 after (minimum jerk)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


class Controller:
    """A controller maps ``(t, q, qd)`` to its part of the input vector (book section 11.5).

    Subclasses implement :meth:`__call__` and :meth:`describe`; a controller the
    numba backend can run without leaving machine code also implements
    :meth:`compiled` (the float array read by the kernel ``controlled_inputs``).
    """

    n_inputs = 0

    def __call__(self, t, q, qd):
        raise NotImplementedError

    def describe(self) -> dict:
        raise NotImplementedError

    def compiled(self):
        return None


# Layout of the compiled block (floats): header, then arrays.
_HEADER = ("n_x", "n_v", "i_T", "T_max", "i_xd", "i_yd", "i_psi", "t0", "t_s", "ff0", "ff1")


class StateFeedback(Controller):
    """Saturated, gain-scheduled linear state feedback on the steer torque (section 11.5).

    .. math:: T_\\delta = \\mathrm{sat}_{T_{max}}\\Big(T_{ff}(t) - \\sum_j K_j(v)
              \\,(y_{i_j} - r_j(t))\\Big)

    with ``y = [q; qd]``, ``r_j(t) = a_j + b_j t + c_j s((t - t0) / t_s)``,
    ``T_ff = ff0 + ff1 s(...)`` and ``K(v)`` interpolated linearly in the table
    ``speeds (n_v)``, ``gains (n_v, n_x)`` at the forward speed
    ``v = x2dot cos psi2 + y2dot sin psi2`` (held at the ends of the table).

    Parameters
    ----------
    n_inputs, input_index : int
        Length of the input vector and the index of ``T_delta`` in it.
    state_index : sequence of int
        Indices ``i_j`` into ``y = [q; qd]`` (n_x).
    speeds, gains : arrays (n_v), (n_v, n_x)
    torque_limit : float
        ``T_max`` (N m), ``inf`` for none.
    speed_index : (i_xd, i_yd, i_psi)
        Indices into ``y`` of the forward speed's parts.
    reference : dict, optional
        ``a, b, c`` (n_x each), ``t0, t_s`` (s), ``ff0, ff1`` (N m).
    info : dict
        What :meth:`describe` reports besides the numbers (name, weights, ...).
    """

    def __init__(self, n_inputs, input_index, state_index, speeds, gains, torque_limit,
                 speed_index, reference=None, info=None):
        self.n_inputs = int(n_inputs)
        self.input_index = int(input_index)
        self.state_index = np.asarray(state_index, dtype=np.int64)
        self.speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
        self.gains = np.atleast_2d(np.asarray(gains, dtype=float))
        nx = self.state_index.size
        if self.gains.shape != (self.speeds.size, nx):
            raise ValueError(f"gains must be (n_v, n_x) = ({self.speeds.size}, {nx}), got "
                             f"{self.gains.shape}")
        if np.any(np.diff(self.speeds) <= 0):
            raise ValueError("the speeds of the gain table must increase")
        if not np.all(np.isfinite(self.gains)):
            raise ValueError("the gain table has non-finite entries")
        T = float(torque_limit)
        if not T > 0:
            raise ValueError(f"torque limit must be > 0 N m, got {torque_limit!r}")
        self.torque_limit = T
        self.speed_index = tuple(int(i) for i in speed_index)
        ref = dict(reference or {})
        self.a = np.asarray(ref.get("a", np.zeros(nx)), dtype=float)
        self.b = np.asarray(ref.get("b", np.zeros(nx)), dtype=float)
        self.c = np.asarray(ref.get("c", np.zeros(nx)), dtype=float)
        self.t0 = float(ref.get("t0", 0.0))
        self.t_s = float(ref.get("t_s", 1.0))
        self.ff0 = float(ref.get("ff0", 0.0))
        self.ff1 = float(ref.get("ff1", 0.0))
        if not self.t_s > 0:
            raise ValueError("the reference's step duration t_s must be > 0 s")
        self.info = dict(info or {})

    def gain_at(self, v):
        """``K(v)`` (n_x) by linear interpolation in the table, held at its ends."""
        sp_, G = self.speeds, self.gains
        if sp_.size == 1 or v <= sp_[0]:
            return G[0].copy()
        if v >= sp_[-1]:
            return G[-1].copy()
        j = int(np.searchsorted(sp_, v, side="right")) - 1
        w = (v - sp_[j]) / (sp_[j + 1] - sp_[j])
        return G[j] + w * (G[j + 1] - G[j])

    def reference_at(self, t):
        """``(r (n_x), T_ff)`` at time ``t``."""
        s = smooth_step((t - self.t0) / self.t_s)
        return self.a + self.b * t + self.c * s, self.ff0 + self.ff1 * s

    def torque(self, t, y):
        """The saturated steer torque (N m) at ``(t, y)``."""
        i_xd, i_yd, i_psi = self.speed_index
        v = y[i_xd] * math.cos(y[i_psi]) + y[i_yd] * math.sin(y[i_psi])
        K = self.gain_at(v)
        r, ff = self.reference_at(t)
        T = ff - float(K @ (np.asarray(y)[self.state_index] - r))
        return min(max(T, -self.torque_limit), self.torque_limit)

    def __call__(self, t, q, qd):
        u = np.zeros(self.n_inputs)
        u[self.input_index] = self.torque(t, np.concatenate([q, qd]))
        return u

    def compiled(self):
        """The block read by the numba kernel ``controlled_inputs`` (a float64 array)."""
        head = [self.state_index.size, self.speeds.size, self.input_index,
                min(self.torque_limit, 1e300), *self.speed_index, self.t0, self.t_s,
                self.ff0, self.ff1]
        return np.concatenate([np.array(head, dtype=float), self.state_index.astype(float),
                               self.a, self.b, self.c, self.speeds, self.gains.ravel()])

    def describe(self):
        d = dict(self.info)
        d.update({"torque_limit_Nm": self.torque_limit if math.isfinite(self.torque_limit)
                  else None,
                  "gain_speeds": self.speeds.tolist(), "gains": self.gains.tolist(),
                  "reference": {"a": self.a.tolist(), "b": self.b.tolist(),
                                "c": self.c.tolist(), "t0": self.t0, "t_s": self.t_s,
                                "ff0": self.ff0, "ff1": self.ff1}})
        return d


def _scooter_indices(states):
    from ..models.model import COORDINATES
    n = len(COORDINATES)
    out = []
    for s in states:
        if s.endswith("_d"):
            out.append(n + COORDINATES.index(s[:-2]))
        else:
            out.append(COORDINATES.index(s))
    return out


def make_controller(name, scenario, params=None, *, gain=None, torque_limit=None, Q=None,
                    R=None, schedule=None):
    """The controller ``name`` (in :data:`CONTROLLERS`) for a scooter ``scenario``.

    * ``none`` -> ``None`` (refused for the scenarios that need steering);
    * ``roll-rate`` -> ``T = k s phi2dot`` with ``k = gain`` (N m s/rad);
    * ``lqr`` -> LQR on the lateral states at the scenario's speed; with weights
      ``Q, R`` (:data:`LQR_WEIGHTS` by default). When the speed changes during the
      run (a drive or brake torque), or ``schedule=True``, the gains are tabulated
      over 0.5-15 m/s and interpolated in the forward speed. The lane change adds
      the heading ``psi2`` and the lateral position ``y2`` to the states (the
      outer loop), with the offset as a smooth step of ``y2``'s reference; the turn
      adds ``psi2`` with the reference ``v t / radius`` and the steady-turn
      lean, steer and torque of :func:`steady_turn` as references and feedforward.

    ``torque_limit`` in N m (default :data:`DEFAULT_TORQUE_LIMIT`).
    """
    from ..models.model import COORDINATES, INPUTS
    from ..models.scenarios import NEEDS_CONTROLLER
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; choose one of: {', '.join(CONTROLLERS)}")
    limit = DEFAULT_TORQUE_LIMIT if torque_limit is None else torque_limit
    if not (isinstance(limit, (int, float)) and limit > 0 and not math.isnan(limit)):
        raise ValueError(f"torque limit must be a number > 0 N m, got {torque_limit!r}")
    if gain is not None and not (isinstance(gain, (int, float)) and math.isfinite(gain)):
        raise ValueError(f"gain must be a finite number, got {gain!r}")
    sc = scenario
    if sc.name in NEEDS_CONTROLLER and name != "lqr":
        raise ValueError(f"scenario {sc.name} needs the lqr controller (its outer loop on "
                         f"heading and lateral position is designed with it), got {name!r}")
    if name == "none":
        return None
    if name == "lqr" and gain is not None:
        raise ValueError("--gain sets the roll-rate gain; the lqr controller takes weights")
    n = len(COORDINATES)
    common = dict(n_inputs=len(INPUTS), input_index=INPUTS.index("T_delta"),
                  torque_limit=float(limit),
                  speed_index=(n + COORDINATES.index("x2"), n + COORDINATES.index("y2"),
                               COORDINATES.index("psi2")))
    pdict = params.as_dict() if hasattr(params, "as_dict") else params
    if name == "roll-rate":
        k = DEFAULT_ROLL_RATE_GAIN["scooter"] if gain is None else float(gain)
        states = LATERAL_STATES["scooter"]
        K = roll_rate_gain("scooter", k, states)
        return StateFeedback(state_index=_scooter_indices(states), speeds=[sc.speed], gains=K,
                             info={"controller": "roll-rate", "k_Nms_per_rad": k,
                                   "sign": ROLL_STEER_SIGN["scooter"],
                                   "law": "T_delta = k s phi2_d"}, **common)
    lat = LATERAL_STATES["scooter"]
    reference = {}
    if sc.name == "lane-change":
        states = lat[:2] + ("psi2", "y2") + lat[2:]
        Qd = (100.0, 1.0, 10.0, 100.0, 1.0, 1.0)
        reference = {"c": np.array([0, 0, 0, sc.offset, 0, 0], dtype=float),
                     "t0": 0.5, "t_s": 2.5}
    elif sc.name == "turn":
        states = lat[:2] + ("psi2",) + lat[2:]
        Qd = (100.0, 1.0, 10.0, 1.0, 1.0)
        st = steady_turn("scooter", sc.speed, sc.radius, pdict)
        reference = {"a": np.array([st["phi"], st["delta"], 0, 0, 0]),
                     "b": np.array([0, 0, st["yaw_rate"], 0, 0]), "ff0": st["T_delta"]}
    else:
        states = lat
        Qd = None
    Qm, Rm = _weights("scooter", Q if Q is not None else Qd, R, states)
    changes = sc.torque_slope != 0 and sc.torque_sign != 0
    if schedule or (schedule is None and changes):
        speeds = _SCHEDULE_SPEEDS
    else:
        speeds = np.array([sc.speed])
    gains = np.vstack([lqr_gain(ss.A, ss.B, Qm, Rm)
                       for ss in (state_space("scooter", v, pdict, states) for v in speeds)])
    info = {"controller": "lqr", "states": list(states), "Q": Qm.tolist(),
            "R": float(Rm[0, 0]), "law": "T_delta = sat(T_ff - K(v) (x - r(t)))"}
    if sc.name == "turn":
        info["steady_turn_prediction"] = st
    return StateFeedback(state_index=_scooter_indices(states), speeds=speeds, gains=gains,
                         reference=reference, info=info, **common)


# -- checking a run against the linear prediction -----------------------------------------
def matrix_pencil_rates(x, dt, order):
    """Continuous-time eigenvalues of a sum of ``order`` damped exponentials fitted to ``x``.

    The matrix-pencil method: Hankel matrices ``Y0, Y1`` of the samples, the
    ``order`` largest singular directions, ``z = eig(pinv(Y0) Y1)`` and
    ``lambda = log(z) / dt`` (1/s).
    """
    x = np.asarray(x, dtype=float)
    N = x.size
    L = N // 2
    Y = np.array([x[i:i + L + 1] for i in range(N - L)])
    U, s, Vh = np.linalg.svd(Y, full_matrices=False)
    V = Vh[:order].conj().T
    V0, V1 = V[:-1], V[1:]
    z = np.linalg.eigvals(np.linalg.pinv(V0) @ V1)
    return np.log(z.astype(complex)) / dt


def linear_response(ss: StateSpace, K, x0, t):
    """``x(t) = expm((A - B K) t) x0`` at the times ``t`` ((N, k))."""
    Acl = ss.A - ss.B @ np.atleast_2d(K)
    return np.array([expm(Acl * tk) @ x0 for tk in t])


# -- command line -------------------------------------------------------------------------
def add_arguments(parser):
    """Options of ``python -m scooter control``."""
    from .stability import MODEL_NAMES
    parser.add_argument("--model", default="scooter", help="one of: " + ", ".join(MODEL_NAMES))
    parser.add_argument("--speeds", default="0.5:15:0.5",
                        help="speeds, m/s: START:STOP:STEP or a comma list")
    parser.add_argument("--design", default="lqr", help="one of: " + ", ".join(DESIGNS))
    parser.add_argument("--gain", type=float, default=None,
                        help="roll-rate gain k, N m s/rad (design roll-rate)")
    parser.add_argument("--output", required=True, help="write FILE.npz")
    parser.add_argument("--plot", default=None, help="write the closed-loop root locus (PNG)")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")


def run(args) -> int:
    """``python -m scooter control``: closed-loop eigenvalues versus speed."""
    from ..toolkit.errors import UsageError
    from .stability import MODEL_NAMES, parse_speeds
    if args.model not in MODEL_NAMES:
        raise UsageError(f"unknown model {args.model!r}; choose one of: {', '.join(MODEL_NAMES)}")
    if args.design not in DESIGNS:
        raise UsageError(f"unknown design {args.design!r}; choose one of: {', '.join(DESIGNS)}")
    if args.gain is not None and args.design != "roll-rate":
        raise UsageError("--gain is the roll-rate gain: use it with --design roll-rate")
    if args.gain is not None and not math.isfinite(args.gain):
        raise UsageError(f"--gain must be a finite number, got {args.gain}")
    from ..toolkit.atomic import check_output_path
    try:
        check_output_path(args.output, "--output", (".npz",))
        if args.plot:
            check_output_path(args.plot, "--plot", (".png",))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    try:
        speeds = parse_speeds(args.speeds)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    result = design(args.model, speeds, args.design, gain=args.gain)
    result.save_npz(args.output)
    print(result.summary())
    print(f"wrote {args.output}")
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        fig = plot_closed_loop(result)
        _save_figure(fig, args.plot)
        print(f"wrote {args.plot}")
    return 0


def _save_figure(fig, path):
    from ..toolkit.atomic import atomic_path
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")


def plot_closed_loop(result: ControlDesign, axes=None):
    """Real parts versus speed and the root locus, open (grey) and closed loop (book 11.4)."""
    import matplotlib.pyplot as plt
    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), layout="constrained")
    else:
        fig = axes[0].figure
    v = result.speeds
    ax = axes[0]
    for j in range(result.open_loop.shape[1]):
        ax.plot(v, result.open_loop[:, j].real, ".", color="0.7", ms=3)
        ax.plot(v, result.closed_loop[:, j].real, ".", color="C0", ms=3)
    ax.plot([], [], ".", color="0.7", label="open loop")
    ax.plot([], [], ".", color="C0", label=f"closed loop ({result.design})")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("speed v (m/s)")
    ax.set_ylabel("real part of eigenvalue (1/s)")
    lo = np.nanmin(result.closed_loop.real)
    ax.set_ylim(max(lo * 1.05, -30), 10)
    ax.legend(fontsize=8)
    ax = axes[1]
    sc = ax.scatter(result.closed_loop.real.ravel(), result.closed_loop.imag.ravel(),
                    c=np.repeat(v, result.closed_loop.shape[1]), s=6, cmap="viridis")
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel("real part (1/s)")
    ax.set_ylabel("imaginary part (rad/s)")
    ax.set_xlim(max(lo * 1.05, -30), 5)
    fig.colorbar(sc, ax=ax, label="speed v (m/s)")
    return fig
