"""Time simulation of the scooter (book chapter 8).

:func:`simulate` solves the initial conditions (chapter 7), then integrates
``y = [q; qd]`` with an explicit Runge-Kutta method of ``scipy.integrate``
(or an implicit one, ``Radau``/``BDF``, for stiff suspensions) stepped one step
at a time, so that a run that falls over ends cleanly: the deck roll passing
``max_roll``, a normal contact force vanishing (a wheel leaving the ground),
the integrator failing or hitting a guard (step budget, minimum step), a body
passing through the ground or a suspension beyond its travel
(:func:`nonphysical_state`) stops the run, and the result records when and why.

Sign convention of the multipliers: the reactions are ``-D^T lambda``, so the
vertical contact forces on the wheels are ``N_front = -lambda[0]`` and
``N_rear = -lambda[1]`` (N, positive when the ground pushes up).
"""
from __future__ import annotations

import math
import numbers
import platform
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import scipy
from scipy.integrate import BDF, DOP853, RK23, RK45, Radau
from scipy.optimize import brentq

from .atomic import atomic_path, json_text
from .backends import DEFAULT_BACKEND, get_backend
from .initial import scooter_initial_state
from .model import BODIES, CONSTRAINTS, COORDINATES, INPUTS, scooter_model
from .parameters import Parameters
from .scenarios import Scenario, get_scenario

__all__ = ["simulate", "SimulationResult", "METHODS", "DEFAULT_RTOL", "DEFAULT_ATOL",
           "DEFAULT_MAX_STEPS", "DEFAULT_MIN_STEP", "normal_forces"]

METHODS = {"RK45": RK45, "DOP853": DOP853, "RK23": RK23, "Radau": Radau, "BDF": BDF}
#: The explicit methods; ``Radau`` and ``BDF`` are implicit (for stiff suspensions).
EXPLICIT_METHODS = ("RK45", "DOP853", "RK23")
DEFAULT_RTOL = 1e-7
DEFAULT_ATOL = 1e-9
#: Smallest tolerances double precision can meet: scipy's floor ``100 eps`` for
#: ``rtol``, and an ``atol`` far below any length (m), angle (rad) or speed of the model.
MIN_RTOL = 100 * np.finfo(float).eps
MIN_ATOL = 1e-15
#: Step budget of a run (accepted steps) and the shortest step allowed (s). The
#: thesis scenarios take 780 - 2 850 steps for 10 s at the default tolerances.
DEFAULT_MAX_STEPS = 50_000
DEFAULT_MIN_STEP = 1e-10
#: Largest Baumgarte coefficient accepted (1/s): far beyond any use (the thesis
#: takes 50), small enough that ``beta^2`` and ``2 alpha`` cannot overflow.
MAX_BAUMGARTE = 1e6
_PHI2 = COORDINATES.index("phi2")


def normal_forces(lam):
    """Front and rear vertical contact forces (N) from the multipliers: ``-lambda[..., :2]``."""
    return -np.asarray(lam)[..., :2]


@dataclass
class SimulationResult:
    """A simulated run: time histories sampled every ``dt_out`` seconds (book section 8.2).

    Arrays: ``t (N)``, ``q (N, 17)``, ``qd (N, 17)``, ``lam (N, 12)`` (multipliers,
    constraint order of :data:`~scooter.model.CONSTRAINTS`), ``residual (N, 12)``
    (8 holonomic values, 4 nonholonomic velocities), ``energy (N)`` (J),
    ``r (N, 7, 3)`` (CG of bodies 2..8), ``contact (N, 2, 3)`` (front, rear),
    ``rotations (N, 7, 3, 3)``, ``u (N, 8)`` (the inputs, order of
    :data:`~scooter.model.INPUTS`, with a controller's steer torque).
    ``fell_at`` is the time of the fall (s) or None.
    """

    scenario: Scenario
    params: Parameters
    backend: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    lam: np.ndarray
    residual: np.ndarray
    energy: np.ndarray
    r: np.ndarray
    contact: np.ndarray
    rotations: np.ndarray
    fell_at: float | None
    fall_reason: str | None
    meta: dict = field(default_factory=dict)
    u: np.ndarray | None = None

    coordinates = COORDINATES
    constraints = CONSTRAINTS

    def __getitem__(self, name):
        """The time history of a coordinate (``"x2"``) or speed (``"x2_d"``)."""
        if name in COORDINATES:
            return self.q[:, COORDINATES.index(name)]
        if name.endswith("_d") and name[:-2] in COORDINATES:
            return self.qd[:, COORDINATES.index(name[:-2])]
        raise KeyError(f"unknown coordinate {name!r}; coordinates: {', '.join(COORDINATES)}")

    @property
    def normal_forces(self):
        """``(N, 2)``: front and rear vertical contact forces, N."""
        return normal_forces(self.lam)

    @property
    def fell(self) -> bool:
        return self.fell_at is not None

    def save_npz(self, path):
        """Write the arrays and ``meta`` (a JSON string) to an ``.npz`` file, atomically.

        ``.npz`` is appended to a name without it, as numpy does.
        """
        path = str(path)
        if not path.endswith(".npz"):
            path += ".npz"
        with atomic_path(path) as tmp:
            self._write_npz(tmp)
        return path

    def _write_npz(self, path):
        np.savez_compressed(
            path, t=self.t, q=self.q, qd=self.qd, lam=self.lam, residual=self.residual,
            energy=self.energy, r=self.r, contact=self.contact, rotations=self.rotations,
            coordinates=np.array(COORDINATES), constraints=np.array(CONSTRAINTS),
            u=self.u if self.u is not None else np.zeros((len(self.t), 0)),
            meta=json_text(self.meta))

    def summary(self) -> str:
        """A one-screen text summary of the run."""
        s = self.scenario
        end = -1
        lines = [
            f"scenario {s.name}: {s.description}",
            f"backend {self.backend}, alpha = {self.meta['alpha']}, beta = {self.meta['beta']}, "
            f"rtol = {self.meta['rtol']:g}, atol = {self.meta['atol']:g}",
            f"simulated {self.t[end]:.3f} s of {s.t_end:g} s in {self.meta['wall_time_s']:.2f} s wall "
            f"({self.meta['n_steps']} steps, {self.meta['n_rhs']} right-hand sides)",
        ]
        if self.fell:
            lines.append(f"FELL at t = {self.fell_at:.3f} s: {self.fall_reason}")
        else:
            lines.append("completed without a fall")
        Nf, Nr = self.normal_forces[end]
        lines += [
            f"final x2 = {self['x2'][end]:.3f} m, x2dot = {self['x2_d'][end]:.3f} m/s, "
            f"z2 = {self['z2'][end]:.4f} m",
            f"final phi2 = {self['phi2'][end]:.3g} rad, theta2 = {self['theta2'][end]:.4f} rad, "
            f"delta = {self['delta'][end]:.3g} rad, psi2 = {self['psi2'][end]:.3g} rad",
            f"final s43 = {self['s43'][end]:.5f} m, theta62 = {self['theta62'][end]:.5f} rad",
            f"final normal forces: front {Nf:.2f} N, rear {Nr:.2f} N, sum {Nf + Nr:.2f} N "
            f"(weight {self.params.total_mass * self.params.grav:.2f} N)",
            f"max |residual|: holonomic {np.abs(self.residual[:, :8]).max():.2e} m or rad, "
            f"nonholonomic {np.abs(self.residual[:, 8:]).max():.2e} m/s",
            f"energy: {self.energy[0]:.3f} J at start, {self.energy[end]:.3f} J at end",
        ]
        ctrl = self.meta.get("controller", {}).get("controller", "none")
        if ctrl != "none" and self.u is not None:
            T = self.u[:, INPUTS.index("T_delta")]
            lines.append(f"controller {ctrl}: peak |T_delta| {np.abs(T).max():.3f} N m, "
                         f"peak |phi2| {np.abs(self['phi2']).max():.4f} rad, "
                         f"peak |delta| {np.abs(self['delta']).max():.4f} rad")
        return "\n".join(lines)


def _is_real(value) -> bool:
    """A real number (Python or numpy scalar), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _check_positive(name, value, upper=None, allow_zero=False, lower=None):
    ok = _is_real(value) and math.isfinite(value) and (
        value >= 0 if allow_zero else value > 0) and (upper is None or value <= upper) and (
        lower is None or value >= lower)
    if not ok:
        low = f">= {lower:.3g}" if lower is not None else ">= 0" if allow_zero else "> 0"
        rng = f"{low}" + (f" and <= {upper:g}" if upper is not None else "")
        raise ValueError(f"{name} must be a finite number {rng}, got {value!r}")


def guard_reason(kind, t, n_steps, method, max_steps, min_step):
    """The text of a run stopped by a guard: ``kind`` is ``"steps"`` or ``"step size"``."""
    if kind == "steps":
        mean = f", mean step {t / n_steps:.2g} s" if n_steps and t > 0 else ""
        text = f"the step budget of {max_steps} steps ran out at t = {t:.4g} s{mean}"
        more = "raise --max-steps (max_steps)"
    else:
        text = f"the step size fell below the minimum {min_step:g} s at t = {t:.4g} s"
        more = "lower --min-step (min_step)"
    if method in EXPLICIT_METHODS:
        return (text + ": too stiff for the explicit integrator: try --integrator Radau "
                f"(or BDF), or {more}")
    return text + f": {more}, or loosen the tolerances"


class _Fall(Exception):
    pass


def simulate(scenario="constant-speed", *, backend=DEFAULT_BACKEND, params=None, t_end=None,
             speed=None, torque_slope=None, amplitude=None, omega=None, alpha=50.0, beta=50.0,
             rtol=DEFAULT_RTOL, atol=DEFAULT_ATOL, max_roll=math.pi / 4, dt_out=None,
             method="RK45", progress=True, model=None, liftoff_tolerance=None,
             integrator="auto", max_steps=DEFAULT_MAX_STEPS, min_step=DEFAULT_MIN_STEP,
             controller=None, gain=None, torque_limit=None, offset=None, radius=None,
             roll_rate=None) -> SimulationResult:
    """Simulate a scenario and return a :class:`SimulationResult` (book section 8.2).

    Parameters
    ----------
    scenario : str or Scenario
        One of ``constant-speed, motor, brake, rider-pitch, rider-roll``.
    backend : str
        A registered backend (:func:`~scooter.backends.available_backends`).
    params : Parameters or dict, optional
        Physical parameters (thesis values by default).
    t_end, speed, torque_slope, amplitude, omega : float, optional
        Override the scenario's settings (s, m/s, N m/s, rad, rad/s).
    alpha, beta : float
        Baumgarte coefficients (1/s); the thesis uses 50, 50.
    rtol, atol : float
        Integrator tolerances (as in ``scipy.integrate.solve_ivp``), at least
        :data:`MIN_RTOL` and :data:`MIN_ATOL` (what double precision can meet).
    max_roll : float
        Deck roll (rad) at which the scooter counts as fallen.
    dt_out : float, optional
        Output sampling interval (s); default 0.01 s, or ``t_end / 10`` for runs
        shorter than 0.1 s.
    method : str
        ``RK45`` (default), ``DOP853`` or ``RK23`` (explicit), ``Radau`` or ``BDF``
        (implicit, for stiff suspensions; always the scipy stepping loop).
    max_steps : int
        Step budget: the run stops (with the reason) after this many accepted steps.
    min_step : float
        Shortest step (s) allowed before the run stops as too stiff.
    liftoff_tolerance : float, optional
        Tension (N) a contact may carry before the run counts as a wheel leaving
        the ground; default 1 % of the total weight. The contact constraints are
        bilateral, so a normal force below ``-liftoff_tolerance`` means the model's
        assumption of permanent contact has failed. (The thesis' unloaded start asks
        for about 1.5 N of tension at the front wheel for 4 ms near t = 0.097 s.)
        ``math.inf`` keeps the contact bilateral whatever the sign, as the thesis does.
    integrator : str
        ``auto`` uses the backend's own compiled integrator when it has one
        (a method ``integrate`` with the signature of :func:`_integrate_scipy`),
        otherwise ``scipy``: the stepping loop of this module.
    controller : str or Controller, optional
        The rider's steer-torque controller (book chapter 11): ``none``, ``lqr``,
        ``roll-rate`` or a :class:`~scooter.control.Controller`; default ``lqr``
        for ``lane-change`` and ``turn``, ``none`` otherwise.
    gain, torque_limit : float, optional
        Roll-rate gain k (N m s/rad) and steer-torque limit (N m, default 10).
    offset, radius, roll_rate : float, optional
        Lane-change offset (m), turn radius (m) and the initial deck roll rate
        ``phi2dot(0)`` (rad/s).
    """
    wall0 = time.perf_counter()
    if isinstance(scenario, Scenario):
        sc = scenario.validated()
        changes = dict(t_end=t_end, speed=speed, torque_slope=torque_slope, amplitude=amplitude,
                       omega=omega, offset=offset, radius=radius, roll_rate=roll_rate)
        if any(v is not None for v in changes.values()):
            from dataclasses import replace
            sc = replace(sc, **{k: float(v) for k, v in changes.items() if v is not None}).validated()
    else:
        sc = get_scenario(scenario, t_end=t_end, speed=speed, torque_slope=torque_slope,
                          amplitude=amplitude, omega=omega, offset=offset, radius=radius,
                          roll_rate=roll_rate)
    if params is None:
        params = Parameters()
    elif isinstance(params, dict):
        params = Parameters(**params)
    elif not isinstance(params, Parameters):
        raise ValueError(f"params must be a Parameters object or a dict, got {type(params).__name__}")
    _check_positive("alpha", alpha, upper=MAX_BAUMGARTE, allow_zero=True)
    _check_positive("beta", beta, upper=MAX_BAUMGARTE, allow_zero=True)
    _check_positive("rtol", rtol, upper=0.1, lower=MIN_RTOL)
    _check_positive("atol", atol, upper=1.0, lower=MIN_ATOL)
    _check_positive("max_roll", max_roll, upper=math.pi / 2)
    if dt_out is None:
        dt_out = min(0.01, sc.t_end / 10)
    _check_positive("dt_out", dt_out, upper=sc.t_end)
    if not (isinstance(max_steps, numbers.Integral) and not isinstance(max_steps, (bool, np.bool_))
            and max_steps >= 1):
        raise ValueError(f"max_steps must be a whole number >= 1, got {max_steps!r}")
    _check_positive("min_step", min_step, upper=sc.t_end)
    if liftoff_tolerance is None:
        liftoff_tolerance = 0.01 * params.total_mass * params.grav
    if liftoff_tolerance != math.inf:
        _check_positive("liftoff_tolerance", liftoff_tolerance, allow_zero=True)
    tol = float(liftoff_tolerance)
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of: {', '.join(METHODS)}")
    if integrator not in ("auto", "scipy"):
        raise ValueError(f"unknown integrator {integrator!r}; choose 'auto' or 'scipy'")
    sc = _with_controller(sc, controller, params, gain, torque_limit)
    model = model if model is not None else scooter_model(progress=progress)
    be = get_backend(backend, model, progress=progress)
    p = params.vector()
    q0, qd0 = scooter_initial_state(be, params, sc.speed, sc.inputs(0.0),
                                    roll_rate=sc.roll_rate)
    n = be.n
    y0 = np.concatenate([q0, qd0])
    t_grid = np.arange(0.0, sc.t_end + 0.5 * dt_out, dt_out)
    t_grid[-1] = min(t_grid[-1], sc.t_end)
    say = (lambda msg: print(msg, file=sys.stderr, flush=True)) if progress else (lambda msg: None)
    # a backend's compiled integrator is Dormand-Prince 5(4), i.e. method RK45
    compiled = getattr(be, "integrate", None) if integrator == "auto" and method == "RK45" else None
    run = compiled if compiled is not None else _integrate_scipy
    say(f"[simulate {sc.name}] backend {be.name}, t_end = {sc.t_end:g} s, "
        f"integrator {'compiled' if compiled is not None else 'scipy ' + method}")
    T, Y, fell_at, reason, n_steps, n_rhs = run(
        be, sc, p, y0, t_grid, alpha=alpha, beta=beta, rtol=rtol, atol=atol, max_roll=max_roll,
        liftoff_tolerance=tol, method=method, say=say, max_steps=int(max_steps),
        min_step=float(min_step))
    if fell_at is not None:
        say(f"[simulate {sc.name}] stopped at t = {fell_at:.3f} s: {reason}")
    integrate_s = time.perf_counter() - wall0
    post = _post_process(be, sc, p, T, Y, alpha, beta)
    bad = nonphysical_state(T, Y[:, :n], post["r"])
    if bad is not None and (fell_at is None or T[bad[0]] <= fell_at):
        k, reason = bad
        fell_at = float(T[k])
        T, Y = T[:k + 1], Y[:k + 1]
        post = {key: value[:k + 1] for key, value in post.items()}
        say(f"[simulate {sc.name}] not physical at t = {fell_at:.3f} s: {reason}")
    wall = time.perf_counter() - wall0
    meta = {
        "scenario": sc.name,
        "settings": {"t_end": sc.t_end, "speed": sc.speed, "torque_slope": sc.torque_slope,
                     "torque_sign": sc.torque_sign, "amplitude": sc.amplitude, "omega": sc.omega,
                     "rider_axis": sc.rider_axis, "roll_rate": sc.roll_rate,
                     "offset": sc.offset, "radius": sc.radius},
        "controller": (sc.controller.describe() if sc.controller is not None
                       else {"controller": "none"}),
        "parameters": params.as_dict(),
        "backend": be.name, "alpha": alpha, "beta": beta, "rtol": rtol, "atol": atol,
        "method": method, "max_roll": max_roll, "dt_out": dt_out,
        "liftoff_tolerance_N": tol,
        "min_normal_force_N": [float(np.nanmin(-post["lam"][:, 0])),
                               float(np.nanmin(-post["lam"][:, 1]))],
        "fell_at": fell_at, "fall_reason": reason,
        "wall_time_s": wall, "integration_time_s": integrate_s,
        "n_rhs": n_rhs, "n_steps": n_steps, "integrator": "compiled" if compiled else "scipy",
        "versions": _versions(),
    }
    return SimulationResult(scenario=sc, params=params, backend=be.name, t=T, q=Y[:, :n],
                            qd=Y[:, n:], fell_at=fell_at, fall_reason=reason, meta=meta, **post)


def _with_controller(sc, controller, params, gain, torque_limit):
    """``sc`` with its steer-torque controller (book section 11.5)."""
    from dataclasses import replace

    from .control import Controller, make_controller
    from .scenarios import NEEDS_CONTROLLER
    if isinstance(controller, Controller):
        return replace(sc, controller=controller)
    if controller is None:
        if gain is not None or torque_limit is not None:
            raise ValueError("gain and torque_limit need a controller (lqr or roll-rate)")
        controller = "lqr" if sc.name in NEEDS_CONTROLLER else "none"
    if controller == "none" and (gain is not None or torque_limit is not None):
        raise ValueError("gain and torque_limit need a controller (lqr or roll-rate)")
    return replace(sc, controller=make_controller(controller, sc, params, gain=gain,
                                                  torque_limit=torque_limit))


#: Travel of the suspensions (book section 8.2): the front slider ``s43`` (m, along
#: the stem, negative in compression) and the rear swing arm ``theta62`` (rad). The
#: model has no end stops; MODEL.md gives none, so these are set well beyond what any
#: thesis scenario uses (``|s43| <= 5.8 mm``, ``0 <= theta62 <= 0.15 rad``) and within
#: what the geometry allows (the slider is 0.516 m long; the 0.115 m arm turning
#: 0.35 rad lifts the rear wheel by about 40 mm).
SUSPENSION_TRAVEL = {"s43": (-0.05, 0.05), "theta62": (-0.35, 0.35)}
#: Bodies whose centre of mass must stay above the ground ``z = 0`` (names for messages).
ABOVE_GROUND = {"2": "the deck", "3": "the stem", "5": "the front wheel centre",
                "7": "the rear wheel centre", "8": "the rider"}


def nonphysical_state(T, q, r):
    """``(k, reason)`` for the first output sample ``k`` that is not physical, else None.

    Checks every sample (``T (N)``, ``q (N, 17)``, CG positions ``r (N, 7, 3)``):
    a body of :data:`ABOVE_GROUND` with its centre of mass below the ground, or
    a suspension beyond :data:`SUSPENSION_TRAVEL`. The model itself knows of
    neither (the contacts are bilateral, the springs linear), so a run can
    otherwise go on with the deck under the road. Sampled on the output grid:
    the fall time is that of the first sample where it is seen.
    """
    first = []
    for name, (low, high) in SUSPENSION_TRAVEL.items():
        v = q[:, COORDINATES.index(name)]
        out = np.nonzero((v < low) | (v > high))[0]
        if out.size:
            k = int(out[0])
            what = "front suspension" if name == "s43" else "rear suspension"
            unit = "m" if name == "s43" else "rad"
            first.append((k, f"the {what} went beyond its travel ({name} = {v[k]:.4g} {unit}, "
                             f"travel {low:g} to {high:g} {unit})"))
    for body, label in ABOVE_GROUND.items():
        z = r[:, BODIES.index(body), 2]
        out = np.nonzero(z < 0)[0]
        if out.size:
            k = int(out[0])
            first.append((k, f"{label} passed through the ground (centre of mass "
                             f"z = {z[k]:.3g} m)"))
    return min(first, key=lambda item: item[0]) if first else None


def fall_reasons(max_roll, liftoff_tolerance):
    """Texts of the three fall events, in the order of :func:`_integrate_scipy`'s event vector."""
    tol = liftoff_tolerance
    return [f"deck roll |phi2| reached {max_roll:.4g} rad",
            f"the front wheel left the ground (normal force -lambda1 below -{tol:.3g} N)",
            f"the rear wheel left the ground (normal force -lambda2 below -{tol:.3g} N)"]


def _integrate_scipy(be, sc, p, y0, t_grid, *, alpha, beta, rtol, atol, max_roll,
                     liftoff_tolerance, method, say, max_steps=DEFAULT_MAX_STEPS,
                     min_step=DEFAULT_MIN_STEP):
    """Step a ``scipy.integrate`` solver to ``t_grid[-1]`` watching the fall events.

    Returns ``(T, Y, fell_at, reason, n_steps, n_rhs)``: output times and states
    (the grid up to the fall, plus the fall instant), the fall time (s) or None,
    its reason, and the numbers of steps and right-hand-side evaluations. The run
    also stops after ``max_steps`` accepted steps or at a step shorter than
    ``min_step`` (s) (except the last, clipped at ``t_end``). This is the
    contract a backend's own ``integrate`` method fulfils too.
    """
    wall0 = time.perf_counter()
    n = be.n
    tol = liftoff_tolerance
    t_end = t_grid[-1]
    stats = {"n_rhs": 0, "n_steps": 0}
    last = {}

    implicit = method not in EXPLICIT_METHODS

    def fun(t, y):
        stats["n_rhs"] += 1
        qdd, lam = be.accelerations(t, y[:n], y[n:], p, sc.inputs_at(t, y[:n], y[n:]), alpha,
                                    beta)
        if not (np.all(np.isfinite(qdd)) and np.all(np.isfinite(lam))) and not implicit:
            raise _Fall("the accelerations became non-finite")
        last["t"], last["y"], last["lam"] = t, y, lam
        return np.concatenate([y[n:], qdd])

    def lam_at(t, y):
        if last.get("t") == t and np.array_equal(last.get("y"), y):
            return last["lam"]
        return be.accelerations(t, y[:n], y[n:], p, sc.inputs_at(t, y[:n], y[n:]), alpha,
                                beta)[1]

    def events(t, y):
        """Positive while upright and loaded: roll margin, front and rear normal forces."""
        lam = lam_at(t, y)
        return np.array([max_roll - abs(y[_PHI2]), -lam[0] + tol, -lam[1] + tol])

    event_reasons = fall_reasons(max_roll, tol)
    out_t, out_y = [0.0], [y0]
    k_next = 1
    fell_at, reason = None, None
    solver = METHODS[method](fun, 0.0, y0, t_end, rtol=rtol, atol=atol)
    g_prev = events(0.0, y0)
    if np.any(g_prev <= 0):
        fell_at, reason = 0.0, event_reasons[int(np.argmax(g_prev <= 0))] + " at the start"
    report_every = t_end / 10
    next_report = report_every
    while fell_at is None and solver.status == "running":
        t_old = solver.t
        # An implicit method's Newton iterations may try wild states; it rejects them
        # itself (and the step-size guard stops a run that cannot go on).
        mode = "ignore" if implicit else "raise"
        try:
            with np.errstate(over=mode, invalid=mode, divide=mode):
                msg = solver.step()
        except (_Fall, np.linalg.LinAlgError, FloatingPointError, ValueError) as exc:
            fell_at, reason = t_old, f"the integrator failed: {exc}"
            break
        if solver.status == "failed":
            fell_at, reason = t_old, f"the integrator failed: {msg}"
            break
        stats["n_steps"] += 1
        if solver.t < t_end and solver.step_size < min_step:
            fell_at = solver.t
            reason = guard_reason("step size", solver.t, stats["n_steps"], method, max_steps,
                                  min_step)
        elif stats["n_steps"] >= max_steps and solver.t < t_end:
            fell_at = solver.t
            reason = guard_reason("steps", solver.t, stats["n_steps"], method, max_steps,
                                  min_step)
        dense = solver.dense_output()
        t_new = solver.t
        g_new = events(t_new, solver.y)
        t_stop = t_new
        crossed = np.nonzero((g_prev > 0) & (g_new <= 0))[0]
        if crossed.size:
            times = []
            for i in crossed:
                gi = lambda tt, i=i: events(tt, dense(tt))[i]  # noqa: E731
                try:
                    times.append(brentq(gi, t_old, t_new, xtol=1e-10))
                except ValueError:
                    times.append(t_new)
            j = int(np.argmin(times))
            t_stop = times[j]
            fell_at, reason = t_stop, event_reasons[crossed[j]]
        while k_next < len(t_grid) and t_grid[k_next] <= t_stop + 1e-12:
            out_t.append(t_grid[k_next])
            out_y.append(dense(t_grid[k_next]))
            k_next += 1
        if fell_at is not None and out_t[-1] < t_stop:
            out_t.append(t_stop)
            out_y.append(dense(t_stop))
        g_prev = g_new
        if t_new >= next_report:
            say(f"[simulate {sc.name}] t = {t_new:6.2f} s of {t_end:g} s "
                f"({100 * t_new / t_end:3.0f} %), {time.perf_counter() - wall0:.1f} s wall")
            next_report += report_every
    return np.array(out_t), np.array(out_y), fell_at, reason, stats["n_steps"], stats["n_rhs"]


def _post_process(be, sc, p, T, Y, alpha, beta):
    n = be.n
    N = len(T)
    lam = np.zeros((N, be.m))
    residual = np.zeros((N, be.m))
    energy = np.zeros(N)
    r = np.zeros((N, len(BODIES), 3))
    contact = np.zeros((N, 2, 3))
    rotations = np.zeros((N, len(BODIES), 3, 3))
    u = np.zeros((N, len(INPUTS)))
    for k in range(N):
        u[k] = sc.inputs_at(T[k], Y[k, :n], Y[k, n:])
        with np.errstate(all="ignore"):
            out = be.sample(T[k], Y[k, :n], Y[k, n:], p, u[k], alpha, beta)
        lam[k], residual[k], energy[k] = out["lam"], out["residual"], out["energy"]
        r[k], rotations[k] = out["positions"], out["rotations"]
        contact[k] = [out["points"]["contact_front"], out["points"]["contact_rear"]]
    return dict(lam=lam, residual=residual, energy=energy, r=r, contact=contact,
                rotations=rotations, u=u)


def _versions():
    import sympy

    from . import __version__
    return {"scooter": __version__, "python": platform.python_version(), "numpy": np.__version__,
            "scipy": scipy.__version__, "sympy": sympy.__version__}
