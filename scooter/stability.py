"""Linear stability of steady straight running: eigenvalues versus speed (book chapter 9).

The method, for a model with holonomic constraints ``C(q) = 0`` and
nonholonomic constraints ``B(q) qd = 0``:

1. *Coordinate partitioning.* Split ``q`` into independent ``q_i`` and
   dependent ``q_d`` (``C(q_i, q_d) = 0`` gives ``q_d``, Newton's method), and the
   speeds into independent ``u`` and the rest (``D qd = 0`` gives them:
   ``D_d qd_d = -D_i u``). The reduced state is ``x = (q_i, u)`` and

   .. math:: \\dot x = f(x) = (\\dot q_i,\\; \\ddot q[u]),

   with ``qdd`` from the augmented system ``[[M, D^T], [D, 0]] (qdd, lambda) =
   (Q + Qv, -Ddot qd - Edot)`` (no Baumgarte terms: the state is on the
   constraint manifold by construction).
2. *Reference.* Upright, straight, at speed ``v``; free in-plane coordinates
   (the suspensions) at static equilibrium, found by Newton's method on their
   accelerations.
3. *Exact differentiation.* The state matrix ``A = df/dx`` by the complex
   step, ``A e_k = Im f(x0 + i h e_k) / h`` with ``h = 1e-30``: no subtraction,
   so no cancellation error; the numpy functions of the derived model are
   evaluated in complex arithmetic (this needs analytic expressions: no ``abs``
   or ``sign``, which :class:`ComplexFunctions` checks).
4. *Ignorable coordinates.* Position on the ground, heading, wheel angles and
   the forward speed do not feed back (their columns of ``A`` vanish in the other
   rows, which is checked); dropping them leaves the state matrix whose
   eigenvalues decide stability.
5. *Modes.* Each root is named from its eigenvector at that speed alone: the
   lateral ones weave (oscillatory), castering (the most steer-dominated real
   root) or capsize (the other real roots), the in-plane ones of the scooter's
   suspensions bounce and pitch; see :func:`name_lateral` and
   :func:`name_in_plane`. A sweep follows each root by continuity
   (:func:`track`) and names it at every speed by the same rules.
6. *Check.* :func:`settling_fit` and :func:`perturbation_run` fit the roots of
   the full nonlinear model (:func:`matrix_pencil`) to compare.

With the kept coordinates ``y`` and ``M_r = S^T M S`` (``S = dqd/du``), the
second-order form ``M_r y'' + C y' + K y = 0`` has ``C = -M_r A_uu`` and
``K = -M_r A_uq``; for the benchmark bicycle ``C = v C1`` and ``K = g K0 + v^2 K2``.

>>> lin = linearise("benchmark-bicycle", 5.0, progress=False)
>>> lin.state_names
('phi', 'delta', 'phi_d', 'delta_d')
>>> bool(max(lin.eigenvalues.real) < 0)
True
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import sympy as sp
from scipy.optimize import brentq, root

__all__ = ["ComplexFunctions", "SteadyRunning", "Linearisation", "StabilityResult",
           "STEADY_RUNNING", "MODEL_NAMES", "get_model", "linearise", "eigenvalues_vs_speed",
           "benchmark_coefficients", "name_lateral", "name_in_plane", "critical_speeds", "track",
           "parse_speeds", "perturbation_run", "PerturbationRun", "matrix_pencil", "settling_fit",
           "SettlingFit", "plot_eigenvalues", "plot_root_locus", "add_arguments", "run"]

H_STEP = 1e-30           # complex step
_FUNCTIONS: dict = {}    # model key -> ComplexFunctions


# -- complex-capable numeric functions --------------------------------------------------
class ComplexFunctions:
    """The derived model's pieces as numpy functions that accept complex arguments.

    Made by ``sympy.lambdify`` like the ``lambdify`` backend, but evaluated
    without casting to float, so that the complex step can pass through them.
    Raises ``ValueError`` if an expression is not analytic (``Abs``, ``sign``, ...).
    """

    PIECES = ("L", "lqd", "Mhat", "Qhat", "Qhat_v", "C", "Cq", "B", "Ddot_qd", "Edot")

    def __init__(self, model):
        self.model = model
        self.n = len(model.q)
        self.mh = len(model.holonomic_names)
        args = [model.q, model.qd, model.t, model.parameters, model.inputs]
        bad = (sp.Abs, sp.sign, sp.Heaviside, sp.Min, sp.Max, sp.floor, sp.ceiling)
        self._f = {}
        for name in self.PIECES:
            expr = getattr(model, name)
            found = expr.atoms(*bad)
            if found:
                raise ValueError(f"piece {name} of model {model.name} is not analytic "
                                 f"({sorted(map(str, found))[:3]}): the complex step needs "
                                 "analytic expressions")
            self._f[name] = sp.lambdify(args, expr, modules="numpy", cse=True)

    def _eval(self, name, q, qd, p, u):
        return np.asarray(self._f[name](q, qd, 0.0, p, u), dtype=complex)

    def constraint_values(self, q, p, u):
        """``C`` (mh) and ``C_q`` (mh x n) at ``q`` (complex)."""
        z = np.zeros(self.n, dtype=complex)
        return self._eval("C", q, z, p, u).ravel(), self._eval("Cq", q, z, p, u)

    def D(self, q, p, u):
        """``D = [C_q; B]`` (m x n)."""
        z = np.zeros(self.n, dtype=complex)
        return np.vstack([self._eval("Cq", q, z, p, u), self._eval("B", q, z, p, u)])

    def accelerations(self, q, qd, p, u):
        """``qdd`` (n) and ``lambda`` (m) from the augmented system without Baumgarte terms."""
        L = self._eval("L", q, qd, p, u)
        lqd = self._eval("lqd", q, qd, p, u).ravel()
        Mhat = self._eval("Mhat", q, qd, p, u)
        f = L.T @ (self._eval("Qhat", q, qd, p, u).ravel() + self._eval("Qhat_v", q, qd, p, u).ravel()
                   - Mhat @ lqd)
        M = L.T @ Mhat @ L
        D = self.D(q, p, u)
        gamma = -self._eval("Ddot_qd", q, qd, p, u).ravel() - self._eval("Edot", q, qd, p, u).ravel()
        n, m = self.n, D.shape[0]
        A = np.zeros((n + m, n + m), dtype=complex)
        A[:n, :n], A[:n, n:], A[n:, :n] = M, D.T, D
        x = np.linalg.solve(A, np.concatenate([f, gamma]))
        return x[:n], x[n:], M


def complex_functions(model) -> ComplexFunctions:
    """The :class:`ComplexFunctions` of ``model``, built once per process."""
    if model.key not in _FUNCTIONS:
        _FUNCTIONS[model.key] = ComplexFunctions(model)
    return _FUNCTIONS[model.key]


# -- what "steady straight running" means for each model ---------------------------------
@dataclass(frozen=True)
class SteadyRunning:
    """The reference motion and the coordinate partitioning of a model (book section 9.1).

    Names are coordinate names; a speed is named ``<coordinate>_d``.

    * ``dependent`` -- coordinates solved from ``C(q) = 0``, with ``guess``.
    * ``speeds`` -- the independent speeds ``u``; ``forward`` is the one equal
      to ``v`` at the reference (the others are zero there).
    * ``equilibrium`` -- independent coordinates found from static equilibrium
      (their accelerations zero); the other independent coordinates are zero.
    * ``ignorable`` -- states dropped after the check that nothing depends on them.
    * ``groups`` -- ``(namer, coordinates)``: which kept coordinates form the
      lateral and the in-plane motions, named by :func:`name_lateral` and
      :func:`name_in_plane`.
    * ``heave, pitch, length`` -- the base body's height and pitch coordinates
      and a length (m) to compare heave with pitch when naming in-plane modes.
    * ``branch`` -- coordinates whose cosine must be +1 (outer side of a tyre).
    """

    coordinates: tuple
    dependent: tuple
    guess: tuple
    speeds: tuple
    forward: str
    equilibrium: tuple
    ignorable: tuple
    groups: tuple
    heave: str = ""
    pitch: str = ""
    length: float = 1.0
    branch: tuple = ()

    @property
    def independent(self):
        return tuple(c for c in self.coordinates if c not in self.dependent)


def _scooter_running(params):
    from .model import COORDINATES
    return SteadyRunning(
        coordinates=COORDINATES,
        dependent=("z2", "theta2", "phi82", "theta82", "xi5", "xi7", "eta5", "eta7"),
        guess=(params["zB"] + 1.0, 0.0, 0.0, 0.0, math.pi / 2, math.pi / 2, 2 * math.pi,
               2 * math.pi),
        speeds=("x2", "phi2", "delta", "theta62", "s43"),
        forward="x2",
        equilibrium=("theta62", "s43"),
        ignorable=("x2", "y2", "psi2", "theta76", "theta54", "x2_d"),
        groups=(("lateral", ("phi2", "delta")), ("in-plane", ("theta62", "s43"))),
        heave="z2", pitch="theta2", length=params["w"] / 2, branch=("eta5", "eta7"))


def _bicycle_running(params):
    from .bicycle import BICYCLE_COORDINATES
    return SteadyRunning(
        coordinates=BICYCLE_COORDINATES,
        dependent=("z", "theta", "xiR", "xiF"),
        guess=(params["rR"], 0.0, math.pi / 2, math.pi / 2),
        speeds=("x", "phi", "delta"),
        forward="x",
        equilibrium=(),
        ignorable=("x", "y", "psi", "thetaR", "thetaF", "x_d"),
        groups=(("lateral", ("phi", "delta")),))


MODEL_NAMES = ("scooter", "benchmark-bicycle")
STEADY_RUNNING = {"scooter": _scooter_running, "benchmark-bicycle": _bicycle_running}


def get_model(name, progress=False):
    """The derived model ``name`` (one of :data:`MODEL_NAMES`), cached per process by
    :func:`scooter.catalog.get_model`."""
    if name not in STEADY_RUNNING:
        raise ValueError(f"unknown model {name!r}; choose one of: {', '.join(MODEL_NAMES)}")
    from .catalog import get_model as catalog_model
    return catalog_model(name, progress=progress)


def _parameters(name, params):
    """``(values dict, vector)`` of the model's parameters with the given changes."""
    if name == "scooter":
        from .parameters import Parameters
        if isinstance(params, Parameters):
            P = params
        else:
            P = Parameters(**(params or {}))
        return P.as_dict(), P.vector()
    from .bicycle import bicycle_parameter_vector, bicycle_parameters
    values = bicycle_parameters(**(params or {}))
    return values, bicycle_parameter_vector(values)


# -- the reduced equations ---------------------------------------------------------------
class ReducedEquations:
    """``x' = f(x)`` in the independent coordinates and speeds (book section 9.1)."""

    def __init__(self, model, spec: SteadyRunning, p):
        self.fun = complex_functions(model)
        self.spec = spec
        self.p = np.asarray(p, dtype=float)
        self.u_in = np.zeros(len(model.inputs))
        idx = {c: i for i, c in enumerate(spec.coordinates)}
        self.idx = idx
        self.i_dep = [idx[c] for c in spec.dependent]
        self.i_ind = [idx[c] for c in spec.independent]
        self.i_u = [idx[c] for c in spec.speeds]
        self.i_rest = [i for i in range(len(spec.coordinates)) if i not in self.i_u]
        self.state_names = tuple(spec.independent) + tuple(f"{c}_d" for c in spec.speeds)
        self.n_q = len(self.i_ind)
        self._q_last = None

    def coordinates(self, q_ind, q_start=None, tol=1e-14, max_iter=30):
        """Full ``q`` with the dependent part solved from ``C(q) = 0`` (Newton, complex-safe).

        Under the complex step ``q_ind = q_i0 + i h e_k`` the imaginary part of
        the solution is ``h dq/dq_k``: the dependent coordinates (the contact
        angles included) follow the independent ones to first order. The real
        and the imaginary parts of ``C`` are therefore tested separately, the
        imaginary one relative to the size ``h`` of the imaginary part of ``q``:
        ``|C|`` alone is dominated by the real part and would accept a start
        that is converged in the real part while ``Im q_d`` is still zero.
        """
        q = np.array(q_start if q_start is not None else self._q_last, dtype=complex)
        q[self.i_ind] = q_ind
        h = np.abs(q.imag).max()

        def converged(C):
            return np.abs(C.real).max() < tol and np.abs(C.imag).max() <= tol * h

        for _ in range(max_iter):
            C, Cq = self.fun.constraint_values(q, self.p, self.u_in)
            if converged(C):
                return q
            q[self.i_dep] -= np.linalg.solve(Cq[:, self.i_dep], C)
        C, _ = self.fun.constraint_values(q, self.p, self.u_in)
        if np.abs(C.real).max() > 1e-10 or np.abs(C.imag).max() > 1e-10 * max(h, 1e-300):
            raise RuntimeError(f"the position problem did not converge (|C| = {np.abs(C).max():.2e})")
        return q

    def speeds(self, q, u):
        """Full ``qd`` with the dependent speeds from ``D_d qd_d = -D_i u``."""
        D = self.fun.D(q, self.p, self.u_in)
        qd = np.zeros(len(q), dtype=complex)
        qd[self.i_u] = u
        qd[self.i_rest] = np.linalg.solve(D[:, self.i_rest], -D[:, self.i_u] @ qd[self.i_u])
        return qd

    def speed_basis(self, q):
        """``S = dqd/du`` (n x n_u) at ``q``."""
        return np.column_stack([self.speeds(q, e) for e in np.eye(len(self.i_u))])

    def rhs(self, x):
        """``f(x) = (dq_i/dt, du/dt)``, complex if ``x`` is."""
        x = np.asarray(x)
        q = self.coordinates(x[:self.n_q])
        qd = self.speeds(q, x[self.n_q:])
        qdd, _lam, _M = self.fun.accelerations(q, qd, self.p, self.u_in)
        return np.concatenate([qd[self.i_ind], qdd[self.i_u]])

    def jacobian(self, x0, columns=None):
        """``df/dx`` at the real point ``x0`` by the complex step (columns optional)."""
        x0 = np.asarray(x0, dtype=float)
        cols = range(len(x0)) if columns is None else columns
        J = np.zeros((len(x0), len(list(cols))))
        for j, k in enumerate(cols):
            x = x0.astype(complex)
            x[k] += 1j * H_STEP
            J[:, j] = self.rhs(x).imag / H_STEP
        return J

    def reference(self, speed, equilibrium_tol=1e-12):
        """``x0`` of upright straight running at ``speed`` (m/s), the free coordinates in equilibrium."""
        spec = self.spec
        q = np.zeros(len(spec.coordinates))
        q[self.i_dep] = spec.guess if self._q_last is None else self._q_last.real[self.i_dep]
        if self._q_last is None:
            def residual(xd):
                q[self.i_dep] = xd
                C, _ = self.fun.constraint_values(q, self.p, self.u_in)
                return C.real

            def jac(xd):
                q[self.i_dep] = xd
                _, Cq = self.fun.constraint_values(q, self.p, self.u_in)
                return Cq.real[:, self.i_dep]
            sol = root(residual, q[self.i_dep].copy(), jac=jac, method="hybr", tol=1e-14)
            q[self.i_dep] = sol.x
            for name in spec.branch:
                if math.cos(q[self.idx[name]]) < 0.99:
                    raise RuntimeError(f"the reference position is on the wrong branch "
                                       f"({name} = {q[self.idx[name]]:.4f} rad)")
        self._q_last = self.coordinates(q[self.i_ind], q_start=q)
        x0 = np.zeros(len(self.state_names))
        x0[self.n_q + spec.speeds.index(spec.forward)] = speed
        eq = [self.state_names.index(c) for c in spec.equilibrium]
        eq_u = [self.state_names.index(f"{c}_d") for c in spec.equilibrium]
        failed = "the static equilibrium of the suspensions did not converge"
        for _ in range(30):
            if not eq:
                break
            try:
                f = self.rhs(x0).real
                if np.abs(f[eq_u]).max() < equilibrium_tol:
                    break
                J = self.jacobian(x0, eq)[eq_u]
            except RuntimeError as exc:          # the position problem failed on the way
                raise RuntimeError(f"{failed} ({exc})") from None
            x0[eq] -= np.linalg.solve(J, f[eq_u])
        else:
            raise RuntimeError(failed)
        self._q_last = self.coordinates(x0[:self.n_q])
        return x0


# -- linearisation -----------------------------------------------------------------------
@dataclass
class Linearisation:
    """The linearised equations about steady straight running at ``speed`` (book section 9.1).

    ``A`` (k x k) is the state matrix of the kept states ``state_names``
    (coordinates, then their speeds, the same order); ``M, C, K`` the second-order
    form ``M y'' + C y' + K y = 0`` of the kept coordinates ``y``;
    ``eigenvalues`` (k) and ``eigenvectors`` (k x k, columns) of ``A``, named
    by ``modes`` (from the eigenvectors, see :func:`name_lateral`). ``A_full`` and ``full_state_names`` before dropping the ignorable
    states; ``q0, qd0`` the reference (all coordinates and speeds).
    """

    model: str
    speed: float
    state_names: tuple
    A: np.ndarray
    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    modes: tuple
    q0: np.ndarray
    qd0: np.ndarray
    A_full: np.ndarray
    full_state_names: tuple
    dropped_coupling: float = 0.0

    def mode(self, name):
        """Eigenvalues named ``name``."""
        return self.eigenvalues[[i for i, m in enumerate(self.modes) if m == name]]


def _cmp_key(lam):
    return (-lam.imag if abs(lam.imag) > 0 else 0.0)


def _is_complex(lam, scale):
    return abs(lam.imag) > 1e-9 * max(1.0, scale)


LATERAL_COLUMNS = ("weave", "weave", "capsize", "castering")
STEER_DOMINANCE = 2.0   # |delta / phi| above which a real lateral root can be castering


def name_lateral(eigenvalues, steer_lean):
    """Names of the four lateral roots from their eigenvectors (book section 9.2).

    ``steer_lean`` holds, for each eigenvalue, the ratio ``|delta / phi|`` of
    the steer and roll amplitudes (rad per rad) of its eigenvector. The names
    describe the motion at this speed alone, with no reference to other speeds:

    * an oscillatory (complex) pair is a **weave**: lean and steer swing together;
    * the real root whose eigenvector is the most steer-dominated is **castering**
      (the front frame turning towards or away from the direction of travel), if
      its steer exceeds :data:`STEER_DOMINANCE` times its lean; both roots of a
      ``+-s`` pair (at standstill) when they tie;
    * every other real root is **capsize**: a lean-dominated, non-oscillatory
      fall (positive root) or recovery (negative root).

    Returns the eigenvalues reordered (complex pairs first by decreasing real
    part, the positive imaginary part first; then the real roots by decreasing
    value) and their names.

    >>> name_lateral([-14.0, -0.3, -0.7 + 4j, -0.7 - 4j], [400, 0.4, 1.3, 1.3])[1]
    ('weave', 'weave', 'capsize', 'castering')
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    rho = np.asarray(steer_lean, dtype=float)
    if lam.size != 4 or rho.shape != lam.shape:
        raise ValueError(f"the lateral motion has 4 eigenvalues and 4 steer/lean ratios, got "
                         f"{lam.size} and {rho.size}")
    scale = np.abs(lam).max()
    cplx = np.array([_is_complex(z, scale) for z in lam])
    up = np.flatnonzero(cplx & (lam.imag > 0))
    up = up[np.argsort(-lam[up].real, kind="stable")]
    order = []
    for k in up:
        partner = np.flatnonzero(cplx & (lam.imag < 0))
        partner = partner[np.argmin(np.abs(lam[partner] - lam[k].conjugate()))]
        order += [int(k), int(partner)]
    real = np.flatnonzero(~cplx)
    real = real[np.argsort(-lam[real].real, kind="stable")]
    order += [int(k) for k in real]
    names = ["weave"] * (len(order) - len(real))
    if len(real):
        top = rho[real].max()
        names += ["castering" if rho[k] >= STEER_DOMINANCE and rho[k] >= (1 - 1e-6) * top
                  else "capsize" for k in real]
    ordered = lam[order]
    n_pairs = len(order) - len(real)
    ordered[n_pairs:] = ordered[n_pairs:].real
    return ordered, tuple(names)


def name_in_plane(eigenvalues, eigenvectors_heave_pitch, length):
    """Names of the four in-plane eigenvalues of the suspensions: bounce and pitch.

    ``eigenvectors_heave_pitch`` (2 x 4) holds each mode's heave (base height,
    m) and pitch (rad). A mode whose heave exceeds the pitch times ``length`` the
    most is **bounce** (front and rear suspensions in phase), the other pair
    **pitch** (out of phase). Returns the eigenvalues ordered ``bounce, bounce,
    pitch, pitch`` and their names.
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    hz, pt = np.abs(eigenvectors_heave_pitch)
    ratio = hz / (hz + length * pt + 1e-300)
    order = np.argsort(-ratio, kind="stable")
    bounce, pitch = lam[order[:2]], lam[order[2:]]
    bounce = bounce[np.argsort([_cmp_key(z) for z in bounce])]
    pitch = pitch[np.argsort([_cmp_key(z) for z in pitch])]
    return np.concatenate([bounce, pitch]), ("bounce", "bounce", "pitch", "pitch")


def _equations(model_name, params, progress):
    model = get_model(model_name, progress=progress)
    values, p = _parameters(model_name, params)
    spec = STEADY_RUNNING[model_name](values)
    return model, values, spec, ReducedEquations(model, spec, p)


def linearise(model="scooter", speed=5.0, params=None, *, progress=True, _equations_cache=None):
    """Linearise ``model`` about upright straight running at ``speed`` (m/s).

    Parameters
    ----------
    model : {"scooter", "benchmark-bicycle"}
    speed : float
        Forward speed ``v`` (m/s), ``>= 0``.
    params : dict or Parameters, optional
        Parameter changes (the thesis' or the benchmark's values otherwise).

    Returns a :class:`Linearisation`.
    """
    if not (isinstance(speed, (int, float, np.floating)) and math.isfinite(speed) and speed >= 0):
        raise ValueError(f"speed must be a finite number >= 0 m/s, got {speed!r}")
    eqs = _equations_cache or _equations(model, params, progress)
    _model, _values, spec, red = eqs
    x0 = red.reference(float(speed))
    A_full = red.jacobian(x0)
    names = red.state_names
    drop = [names.index(s) for s in spec.ignorable]
    keep = [i for i in range(len(names)) if i not in drop]
    scale = max(1.0, np.abs(A_full[np.ix_(keep, keep)]).max())
    coupling = min(np.abs(A_full[np.ix_(keep, drop)]).max(), np.abs(A_full[np.ix_(drop, keep)]).max())
    if coupling > 1e-8 * scale:
        raise RuntimeError(f"the ignorable states {spec.ignorable} are coupled to the others "
                           f"(largest entry {coupling:.3g}): the reference is not steady")
    A = A_full[np.ix_(keep, keep)]
    kept = tuple(names[i] for i in keep)
    # Order: kept coordinates, then their speeds in the same order.
    coords = [s for s in kept if not s.endswith("_d") or s[:-2] not in spec.speeds]
    coords = [c for c in kept if c in spec.independent]
    order = [kept.index(c) for c in coords] + [kept.index(f"{c}_d") for c in coords]
    A = A[np.ix_(order, order)]
    kept = tuple(kept[i] for i in order)
    nk = len(coords)
    q0 = red.coordinates(x0[:red.n_q]).real
    qd0 = red.speeds(q0.astype(complex), x0[red.n_q:]).real
    S = red.speed_basis(q0.astype(complex)).real
    _qdd, _lam, M_full = red.fun.accelerations(q0.astype(complex), qd0.astype(complex), red.p,
                                               red.u_in)
    Mr = S.T @ M_full.real @ S
    iu = [spec.speeds.index(c) for c in coords]
    Mr = Mr[np.ix_(iu, iu)]
    K = -Mr @ A[nk:, :nk]
    Cm = -Mr @ A[nk:, nk:]
    lam, vec, modes = _modes(A, kept, coords, spec, red, x0)
    return Linearisation(model=model if isinstance(model, str) else model.name, speed=float(speed),
                         state_names=kept, A=A, M=Mr, C=Cm, K=K, eigenvalues=lam,
                         eigenvectors=vec, modes=modes, q0=q0, qd0=qd0, A_full=A_full,
                         full_state_names=names, dropped_coupling=float(coupling))


def _modes(A, kept, coords, spec, red, x0):
    """Eigenvalues by group (the lateral and in-plane motions decouple), named and ordered."""
    nk = len(coords)
    all_lam, all_vec, all_names = [], [], []
    for namer, group in spec.groups:
        rows = [coords.index(c) for c in group]
        rows = rows + [nk + r for r in rows]
        lam, vec = np.linalg.eig(A[np.ix_(rows, rows)])
        V = np.zeros((len(kept), len(lam)), dtype=complex)
        V[rows] = vec
        if namer == "lateral":
            ordered, names = name_lateral(lam, np.abs(vec[1]) / (np.abs(vec[0]) + 1e-300))
        else:
            # heave and pitch of the base body in each mode: dq_full/dq_i times the mode shape.
            cols = [red.state_names.index(c) for c in group]
            Jq = np.column_stack([_coordinate_derivative(red, x0, k) for k in cols])
            ih, ip = red.idx[spec.heave], red.idx[spec.pitch]
            hp = np.vstack([Jq[ih] @ vec[:len(group)], Jq[ip] @ vec[:len(group)]])
            ordered, names = name_in_plane(lam, hp, spec.length)
        pick = [int(np.argmin(np.abs(lam - z))) for z in ordered]
        all_lam.append(ordered)
        all_vec.append(V[:, pick])
        all_names += list(names)
    return np.concatenate(all_lam), np.hstack(all_vec), tuple(all_names)


def _coordinate_derivative(red, x0, k):
    """``d q_full / d x_k`` at ``x0`` (complex step through the position problem)."""
    x = x0.astype(complex)
    x[k] += 1j * H_STEP
    return red.coordinates(x[:red.n_q]).imag / H_STEP


def benchmark_coefficients(params=None, speed=5.0):
    """``M, C1, K0, K2`` of the benchmark bicycle from two linearisations (book section 9.2).

    ``C = v C1`` and ``K = g K0 + v^2 K2``: ``K0 = K(v = 0) / g``,
    ``K2 = (K(v) - K(0)) / v^2``, ``C1 = C(v) / v``; exact because ``K`` is
    quadratic and ``C`` linear in ``v``.
    """
    values, _ = _parameters("benchmark-bicycle", params)
    eqs = _equations("benchmark-bicycle", params, False)
    lin0 = linearise("benchmark-bicycle", 0.0, params, _equations_cache=eqs)
    linv = linearise("benchmark-bicycle", speed, params, _equations_cache=eqs)
    g = values["g"]
    return {"M": lin0.M, "C1": linv.C / speed, "K0": lin0.K / g,
            "K2": (linv.K - lin0.K) / speed**2}


# -- eigenvalues versus speed ------------------------------------------------------------
@dataclass
class StabilityResult:
    """Eigenvalues of steady straight running versus speed (book section 9.3).

    ``speeds`` (N, m/s), ``eigenvalues`` (N, k, complex, 1/s) in columns that
    each follow one eigenvalue continuously; ``names`` (N, k) the name of each
    root at each speed, from its eigenvector at that speed alone (see
    :func:`name_lateral`, :func:`name_in_plane`): a column changes name where
    its root changes nature (a weave pair splitting into two real roots);
    ``modes`` (k) labels of the columns, the benchmark's names at standstill
    (the two largest lateral roots there merge into the weave as the speed
    rises), which only say where a column came from; ``critical`` the speeds where a root crosses the
    imaginary axis, by its name there; ``stable`` the self-stable speed
    intervals inside the range.
    """

    model: str
    speeds: np.ndarray
    eigenvalues: np.ndarray
    modes: tuple
    parameters: dict
    names: np.ndarray = None
    critical: dict = field(default_factory=dict)
    stable: list = field(default_factory=list)
    wall_time_s: float = 0.0

    def __post_init__(self):
        if self.names is None:
            self.names = np.tile(np.array(self.modes), (len(self.speeds), 1))

    def mode(self, name):
        """``(N, j)`` eigenvalues of the columns named ``name`` at standstill."""
        return self.eigenvalues[:, [i for i, m in enumerate(self.modes) if m == name]]

    def named(self, name):
        """``(N, k)`` eigenvalues with ``nan`` where the root is not named ``name``."""
        return np.where(self.names == name, self.eigenvalues, np.nan)

    @property
    def meta(self):
        return {"model": self.model, "parameters": self.parameters, "critical_speeds": self.critical,
                "stable_ranges": self.stable, "columns": list(self.modes),
                "wall_time_s": self.wall_time_s}

    def save_npz(self, path):
        """Write ``speeds`` (N), ``eigenvalues`` (N, k), ``modes`` (N, k names), ``columns``
        (k names at standstill) and ``meta`` (JSON) to ``path``, via a temporary file."""
        from .atomic import atomic_path, json_text
        with atomic_path(path) as tmp:
            np.savez_compressed(tmp, speeds=self.speeds, eigenvalues=self.eigenvalues,
                                modes=np.asarray(self.names, dtype=str),
                                columns=np.array(self.modes), meta=json_text(self.meta))

    def summary(self):
        """A few lines of text: critical speeds and stable ranges."""
        lines = [f"model {self.model}: {len(self.speeds)} speeds from {self.speeds.min():g} to "
                 f"{self.speeds.max():g} m/s",
                 f"  modes: {', '.join(dict.fromkeys(self.names.T.ravel()))}"]
        for name, vs in self.critical.items():
            lines.append(f"  {name}: crosses the imaginary axis at "
                         + (", ".join(f"{v:.10g}" for v in vs) + " m/s" if vs else "no speed"))
        if self.stable:
            lines.append("  self-stable for " + ", ".join(f"{a:.6g} < v < {b:.6g} m/s"
                                                          for a, b in self.stable))
        else:
            lines.append("  not self-stable at any speed of the range")
        return "\n".join(lines)


def _groups(modes):
    """Column slices of the mode groups: the lateral modes, then the in-plane ones."""
    lateral = [j for j, m in enumerate(modes) if m in ("weave", "capsize", "castering")]
    other = [j for j in range(len(modes)) if j not in lateral]
    return [g for g in (lateral, other) if g]


def track(eigenvalues, speeds, groups):
    """Reorder each row of ``eigenvalues`` (N, k) so that every column varies continuously.

    Within each group of columns, the eigenvalues at speed ``k`` are assigned to
    the columns by the least total distance to a linear extrapolation from the
    two previous speeds (``scipy.optimize.linear_sum_assignment``). Returns the
    reordered array and the permutations (N, k).
    """
    from scipy.optimize import linear_sum_assignment
    lam = np.array(eigenvalues, dtype=complex)
    out = lam.copy()
    perm = np.tile(np.arange(lam.shape[1]), (lam.shape[0], 1))
    for k in range(1, lam.shape[0]):
        for g in groups:
            g = np.asarray(g)
            pred = out[k - 1, g]
            if k >= 2 and speeds[k - 1] > speeds[k - 2]:
                s = (speeds[k] - speeds[k - 1]) / (speeds[k - 1] - speeds[k - 2])
                pred = pred + s * (out[k - 1, g] - out[k - 2, g])
            rows, cols = linear_sum_assignment(np.abs(pred[:, None] - lam[k, g][None, :]))
            out[k, g[rows]] = lam[k, g[cols]]
            perm[k, g[rows]] = g[cols]
    return out, perm


def _matched(lin, reference, groups):
    """The eigenvalues of ``lin`` in the columns of ``reference`` (nearest assignment)."""
    from scipy.optimize import linear_sum_assignment
    out = np.array(lin.eigenvalues, dtype=complex)
    for g in groups:
        g = np.asarray(g)
        rows, cols = linear_sum_assignment(np.abs(reference[g][:, None] - lin.eigenvalues[g][None, :]))
        out[g[rows]] = lin.eigenvalues[g[cols]]
    return out


def critical_speeds(model, speeds, eigenvalues, modes, params=None, eqs=None, xtol=1e-13,
                    names=None):
    """Refine the speeds where an eigenvalue's real part changes sign (Brent's method).

    ``eigenvalues`` (N, k) are tracked (see :func:`track`), ``modes`` their
    column names (they decide the groups), ``names`` (N, k) the names of the
    roots at each speed (default: ``modes`` at every speed). Returns
    ``(critical, stable)``: a dict name -> sorted list of speeds (m/s) where a
    root of that name crosses the imaginary axis (named at the nearer end of
    the bracketing interval), and the list of ``(v_low, v_high)`` intervals
    where every real part is negative.
    """
    eqs = eqs or _equations(model, params, False)
    groups = _groups(modes)
    speeds = np.asarray(speeds, dtype=float)

    def lam_at(v, k):
        w = (v - speeds[k]) / (speeds[k + 1] - speeds[k])
        ref = (1 - w) * eigenvalues[k] + w * eigenvalues[k + 1]
        return _matched(linearise(model, float(v), params, _equations_cache=eqs), ref, groups)

    def crossings(values, fun):
        out = []
        for k in range(len(speeds) - 1):
            a, b = values[k], values[k + 1]
            if a != 0 and b != 0 and np.sign(a) != np.sign(b):
                out.append(float(brentq(fun, speeds[k], speeds[k + 1], args=(k,), xtol=xtol,
                                        rtol=8.9e-16)))
        return out

    if names is None:
        names = np.tile(np.array(modes), (len(speeds), 1))
    critical = {name: [] for name in dict.fromkeys(list(modes) + list(names.T.ravel()))}
    for j in range(len(modes)):
        for v in crossings(eigenvalues[:, j].real, lambda v, k, j=j: lam_at(v, k)[j].real):
            k = int(np.argmin(np.abs(speeds - v)))
            name = str(names[k, j])
            if not any(abs(v - u) < 1e-9 for u in critical[name]):
                critical[name].append(v)
    for name in critical:
        critical[name].sort()
    overall = eigenvalues.real.max(axis=1)
    edges = crossings(overall, lambda v, k: lam_at(v, k).real.max())
    stable, start = [], (float(speeds[0]) if overall[0] < 0 else None)
    for v in edges:
        if start is None:
            start = v
        else:
            stable.append((float(start), float(v)))
            start = None
    if start is not None:
        stable.append((float(start), float(speeds[-1])))
    return critical, stable


def eigenvalues_vs_speed(model="scooter", speeds=None, params=None, *, refine=True,
                         progress=True, track_step=0.25):
    """Linearise at each speed and collect the named eigenvalues (book section 9.3).

    ``speeds`` (m/s) defaults to 0..10 (bicycle) or 0..15 (scooter) in 0.1 m/s
    steps. The modes are named at standstill by :func:`name_lateral` and
    :func:`name_in_plane` and followed by continuity (:func:`track`); when the
    speeds do not start at 0 the tracking starts from 0 in steps of
    ``track_step``. With ``refine`` the critical speeds are found to ~1e-12 m/s.
    Returns a :class:`StabilityResult`.
    """
    start = time.perf_counter()
    if speeds is None:
        speeds = np.linspace(0.0, 10.0 if model == "benchmark-bicycle" else 15.0, 101)
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    if speeds.ndim != 1 or speeds.size == 0 or not np.all(np.isfinite(speeds)) or speeds.min() < 0:
        raise ValueError("speeds must be a non-empty list of finite speeds >= 0 m/s")
    speeds = np.unique(speeds)
    lead = np.arange(0.0, speeds[0], track_step) if speeds[0] > 0 else np.zeros(0)
    path = np.concatenate([lead, speeds])
    eqs = _equations(model, params, progress)
    results = []
    for k, v in enumerate(path):
        results.append(linearise(model, float(v), params, _equations_cache=eqs))
        if progress and (k + 1) % max(1, len(path) // 10) == 0:
            print(f"[stability {model}] {k + 1}/{len(path)} speeds, "
                  f"{time.perf_counter() - start:.1f} s", file=sys.stderr, flush=True)
    # column labels: the benchmark's convention at standstill (the two largest lateral
    # roots merge into the weave as the speed rises, then capsize and castering)
    modes = tuple(LATERAL_COLUMNS[i] if m in LATERAL_COLUMNS else m
                  for i, m in enumerate(results[0].modes))
    lam, perm = track(np.array([r.eigenvalues for r in results]), path, _groups(modes))
    names = np.array([np.array(r.modes)[pk] for r, pk in zip(results, perm)])
    lam, names = lam[len(lead):], names[len(lead):]
    critical, stable = ({}, [])
    if refine and len(speeds) > 1:
        critical, stable = critical_speeds(model, speeds, lam, modes, params, eqs, names=names)
    values = eqs[1]
    return StabilityResult(model=model, speeds=speeds, eigenvalues=lam, modes=modes,
                           parameters={k: float(v) for k, v in values.items()},
                           names=names, critical=critical, stable=stable,
                           wall_time_s=time.perf_counter() - start)


# -- cross-check with the nonlinear equations ------------------------------------------
def matrix_pencil(signals, dt, order, pencil=None):
    """Fit ``y_j(t_k) = sum_i a_ji exp(s_i t_k)`` to uniformly sampled signals (book section 9.4).

    The matrix pencil method (Hua and Sarkar 1990): the Hankel matrices of the
    signals (each scaled to unit RMS, stacked), truncated to ``order`` singular
    vectors ``V``; the ``z_i = exp(s_i dt)`` are the eigenvalues of
    ``pinv(V[:-1]) V[1:]``, the amplitudes then follow by least squares. For a
    noise-free sum of ``order`` exponentials the fit is exact.

    Parameters
    ----------
    signals : array (m, N) or (N,)
        Samples at ``t_k = k dt``.
    dt : float
        Sampling interval (s).
    order : int
        Number of exponentials.
    pencil : int, optional
        Pencil parameter ``L`` (default ``N // 2``).

    Returns
    -------
    s : array (order,), complex
        The exponents (1/s), sorted by decreasing imaginary part.
    amplitudes : array (m, order), complex
        ``a_ji`` at ``t = 0`` of the samples, in the signals' own units.

    >>> t = np.arange(200) * 0.01
    >>> y = np.exp(-2 * t) * np.cos(30 * t)
    >>> s, _ = matrix_pencil(y, 0.01, 2)
    >>> np.round(s, 9)
    array([-2.+30.j, -2.-30.j])
    """
    Y = np.atleast_2d(np.asarray(signals, dtype=float))
    m, N = Y.shape
    L = int(pencil or N // 2)
    if not 1 <= order <= min(L, N - L):
        raise ValueError(f"order must be between 1 and {min(L, N - L)} for {N} samples, "
                         f"got {order}")
    rms = np.sqrt(np.mean(Y**2, axis=1, keepdims=True)) + 1e-300
    H = np.vstack([np.lib.stride_tricks.sliding_window_view(y, L + 1) for y in Y / rms])
    _, _, Vh = np.linalg.svd(H, full_matrices=False)
    V = Vh[:order].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    s = np.log(z.astype(complex)) / dt
    s = s[np.argsort(-s.imag, kind="stable")]
    Z = np.exp(np.outer(np.arange(N) * dt, s))
    amp = np.linalg.lstsq(Z, Y.T.astype(complex), rcond=None)[0].T
    return s, amp


@dataclass
class SettlingFit:
    """The in-plane roots fitted to the nonlinear settling transient (book section 9.4).

    ``t`` (s) and ``signals`` (4, N: ``theta62, s43, z2, theta2`` minus their
    final values, rad or m) of the constant-speed run from its unloaded start;
    ``fitted`` the four exponents of :func:`matrix_pencil` over ``window`` (s),
    ``predicted`` the bounce and pitch eigenvalues of :func:`linearise` matched
    to them, both (4,) complex (1/s).
    """

    speed: float
    t: np.ndarray
    signals: np.ndarray
    window: tuple
    fitted: np.ndarray
    predicted: np.ndarray
    per_signal: np.ndarray

    @property
    def relative_error(self):
        """``|fitted - predicted| / |predicted|`` for each of the four roots."""
        return np.abs(self.fitted - self.predicted) / np.abs(self.predicted)


SETTLING_SIGNALS = ("theta62", "s43", "z2", "theta2")


def settling_fit(speed=5.0, params=None, *, backend="numba", t_end=4.0, window=(0.6, 3.0),
                 rtol=1e-11, atol=1e-12, dt_out=0.005):
    """Fit the in-plane roots to the free settling of the nonlinear constant-speed run.

    The ``constant-speed`` scenario starts unloaded (the suspensions at their
    free length, book section 8.1) and settles to static equilibrium in a free,
    damped oscillation of bounce and pitch. ``theta62, s43, z2, theta2`` minus
    their values at ``t_end`` are fitted over ``window`` by :func:`matrix_pencil`
    (four exponents, all signals together, and each signal alone into
    ``per_signal`` (4, 4)). Returns a :class:`SettlingFit`.
    """
    from scipy.optimize import linear_sum_assignment

    from .model import COORDINATES
    from .simulate import simulate
    res = simulate("constant-speed", backend=backend, params=params, speed=speed, t_end=t_end,
                   rtol=rtol, atol=atol, dt_out=dt_out, progress=False)
    if res.fell_at is not None:
        raise RuntimeError(f"the constant-speed run fell at {res.fell_at:.3f} s: {res.fall_reason}")
    idx = [COORDINATES.index(c) for c in SETTLING_SIGNALS]
    y = res.q[:, idx].T - res.q[-1, idx][:, None]
    sel = (res.t >= window[0] - 1e-12) & (res.t <= window[1] + 1e-12)
    fitted, _ = matrix_pencil(y[:, sel], dt_out, 4)
    per = np.array([matrix_pencil(row[sel], dt_out, 4)[0] for row in y])
    lin = linearise("scooter", float(speed), params, progress=False)
    inp = np.array([z for z, n in zip(lin.eigenvalues, lin.modes) if n in ("bounce", "pitch")])
    rows, cols = linear_sum_assignment(np.abs(fitted[:, None] - inp[None, :]))
    predicted = inp[cols[np.argsort(rows)]]
    return SettlingFit(speed=float(speed), t=res.t, signals=y, window=tuple(window),
                       fitted=fitted, predicted=predicted, per_signal=per)


@dataclass
class PerturbationRun:
    """A nonlinear run from steady running with a small lateral perturbation (book section 9.4).

    ``t`` (s), ``roll`` and ``steer`` (rad) histories; ``rate`` the fitted growth
    rate (1/s) over ``t >= t_fit``: the real part of the fitted exponent when
    the run starts along a mode (:func:`matrix_pencil` on roll and steer), else
    the slope of ``ln|roll|``; ``fitted`` that exponent (complex, 1/s; its
    imaginary part the frequency in rad/s); ``predicted`` the eigenvalue
    (complex, 1/s) and ``relative_error = |rate - Re predicted| / |Re predicted|``.
    """

    model: str
    speed: float
    t: np.ndarray
    roll: np.ndarray
    rate: float
    predicted: complex
    t_fit: float
    n_rhs: int
    steer: np.ndarray = None
    fitted: complex = complex("nan")
    mode: str = ""

    @property
    def relative_error(self):
        return abs(self.rate - self.predicted.real) / abs(self.predicted.real)

    @property
    def frequency_error(self):
        """``|Im fitted - Im predicted| / |Im predicted|`` (nan for a real root)."""
        if self.predicted.imag == 0:
            return float("nan")
        return abs(abs(self.fitted.imag) - abs(self.predicted.imag)) / abs(self.predicted.imag)


def perturbation_run(model="scooter", speed=5.0, params=None, *, roll=1e-6, along_mode=None,
                     t_end=3.0, t_fit=1.5, alpha=50.0, beta=50.0, rtol=1e-10, atol=1e-13,
                     backend="lambdify", dt_out=0.01):
    """Integrate the full nonlinear equations from a perturbed steady state and fit the growth.

    The reference is that of :func:`linearise`. The perturbation is a roll of
    ``roll`` rad (``along_mode=None``), or the eigenvector of one lateral root:
    ``along_mode`` its index in ``Linearisation.eigenvalues`` or its name (the
    first root of that name), scaled to a roll of ``roll`` (for a complex root
    the real part of the eigenvector, so that the run follows the pair). The
    dependent coordinates and speeds are then solved from the constraints, so
    the run starts on the constraint manifold. Integrated with ``backend``
    (Baumgarte ``alpha, beta``) and ``scipy.integrate.solve_ivp`` (DOP853). A
    run along a mode is fitted by :func:`matrix_pencil` with one exponent for a
    real root, two for a pair, over ``t_fit <= t <= t_end``.
    """
    from scipy.integrate import solve_ivp

    from .backends import get_backend
    eqs = _equations(model, params, False)
    mdl, _values, spec, red = eqs
    lin = linearise(model, speed, params, _equations_cache=eqs)
    x0 = red.reference(float(speed))
    dx = np.zeros_like(x0)
    roll_name, steer_name = spec.groups[0][1][:2]
    name = ""
    if along_mode is None:
        dx[red.state_names.index(roll_name)] = roll
        predicted = complex(lin.eigenvalues[np.argmax(lin.eigenvalues.real)])
    else:
        if isinstance(along_mode, str):
            if along_mode not in lin.modes:
                raise ValueError(f"no root named {along_mode!r} at {speed} m/s; the roots are "
                                 f"{', '.join(lin.modes)}")
            j = lin.modes.index(along_mode)
        else:
            j = int(along_mode)
        if lin.modes[j] in ("bounce", "pitch"):
            raise ValueError(f"root {j} is the in-plane {lin.modes[j]}; see settling_fit")
        lam, vec = lin.eigenvalues[j], lin.eigenvectors[:, j]
        vec = (vec / vec[lin.state_names.index(roll_name)]).real * roll
        for state, value in zip(lin.state_names, vec):
            dx[red.state_names.index(state)] = value
        predicted, name = complex(lam), lin.modes[j]
    x = x0 + dx
    q = red.coordinates(x[:red.n_q]).real
    qd = red.speeds(q.astype(complex), x[red.n_q:]).real
    be = get_backend(backend, mdl, progress=False)
    p, u = red.p, red.u_in
    count = [0]

    def fun(t, y):
        count[0] += 1
        return be.rhs(t, y, p, u, alpha, beta)

    n_out = int(math.floor(t_end / dt_out + 1e-9))
    t_eval = dt_out * np.arange(n_out + 1)          # uniform: the pencil needs equal steps
    sol = solve_ivp(fun, (0.0, t_eval[-1]), np.concatenate([q, qd]), method="DOP853",
                    rtol=rtol, atol=atol, t_eval=t_eval)
    if not sol.success:
        raise RuntimeError(f"the perturbation run failed: {sol.message}")
    phi, delta = sol.y[red.idx[roll_name]], sol.y[red.idx[steer_name]]
    sel = sol.t >= t_fit - 1e-12
    fitted = complex("nan")
    if along_mode is None:
        rate = float(np.polyfit(sol.t[sel], np.log(np.abs(phi[sel])), 1)[0])
    else:
        order = 2 if predicted.imag != 0 else 1
        s, _ = matrix_pencil(np.vstack([phi[sel], delta[sel]]), dt_out, order)
        fitted = complex(s[0])
        rate = float(fitted.real)
    return PerturbationRun(model=model, speed=float(speed), t=sol.t, roll=phi, rate=rate,
                           predicted=predicted, t_fit=t_fit, n_rhs=count[0], steer=delta,
                           fitted=fitted, mode=name)


# -- plots -------------------------------------------------------------------------------
_COLOURS = {"weave": "C0", "capsize": "C1", "castering": "C2", "bounce": "C3", "pitch": "C4"}


_MARKERS = {"weave": "o", "capsize": "s", "castering": "^", "bounce": "D", "pitch": "v"}


def _name_runs(names):
    """``(name, mask)`` for each name of a column, the masks widened by one sample
    so that consecutive runs of different names meet."""
    out = []
    for name in dict.fromkeys(names):
        mask = names == name
        wide = mask.copy()
        wide[1:] |= mask[:-1]
        out.append((str(name), wide))
    return out


def plot_eigenvalues(result, ax=None, imag=True, ylim=None):
    """Real (solid) and imaginary (dotted) parts of the eigenvalues versus speed.

    Each root is coloured by its name at that speed (``result.names``), so a
    column that changes nature (a weave pair splitting into two capsize roots)
    changes colour there. Only the upper half plane's imaginary parts are drawn.
    """
    import matplotlib.pyplot as plt
    if ax is None:
        _fig, ax = plt.subplots(figsize=(7, 4.5))
    seen = set()
    for j in range(result.eigenvalues.shape[1]):
        lam = result.eigenvalues[:, j]
        for name, mask in _name_runs(result.names[:, j]):
            colour = _COLOURS.get(name, "k")
            label = name if name not in seen else None
            seen.add(name)
            ax.plot(result.speeds, np.where(mask, lam.real, np.nan), "-", color=colour,
                    label=label)
            if imag and np.nanmax(np.where(mask, lam.imag, np.nan), initial=0.0) > 0:
                ax.plot(result.speeds, np.where(mask & (lam.imag > 0), lam.imag, np.nan), ":",
                        color=colour)
    ax.axhline(0.0, color="k", lw=0.6)
    for a, b in result.stable:
        ax.axvspan(a, b, color="0.9", zorder=-1)
    ax.set_xlabel("speed v (m/s)")
    ax.set_ylabel("real part (solid), imaginary (dotted) (1/s)")
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.legend(loc="best", fontsize="small")
    ax.set_title(f"{result.model}: eigenvalues versus speed")
    return ax


def plot_root_locus(result, ax=None, xlim=None, ylim=None, colorbar=True):
    """The eigenvalues in the complex plane as the speed rises.

    Marker colour is the speed (colour bar), marker shape the root's name at
    that speed (legend); a thin grey line joins each column's roots.
    """
    import matplotlib.pyplot as plt
    if ax is None:
        _fig, ax = plt.subplots(figsize=(6, 5))
    vmin, vmax = float(result.speeds.min()), float(result.speeds.max())
    sc = None
    for j in range(result.eigenvalues.shape[1]):
        lam = result.eigenvalues[:, j]
        ax.plot(lam.real, lam.imag, "-", lw=0.5, color="0.6", zorder=1)
        for name in dict.fromkeys(result.names[:, j]):
            sel = result.names[:, j] == name
            sc = ax.scatter(lam.real[sel], lam.imag[sel], c=result.speeds[sel], cmap="viridis",
                            vmin=vmin, vmax=vmax, s=14, marker=_MARKERS.get(str(name), "o"),
                            zorder=2, linewidths=0)
    for name in dict.fromkeys(result.names.T.ravel()):
        ax.scatter([], [], marker=_MARKERS.get(str(name), "o"), color="0.3", s=20,
                   label=str(name))
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_xlabel("real part (1/s)")
    ax.set_ylabel("imaginary part (rad/s)")
    if xlim is not None:
        ax.set_xlim(*xlim)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.legend(loc="best", fontsize="small", title="mode (marker)")
    if colorbar and sc is not None:
        ax.figure.colorbar(sc, ax=ax, label="speed v (m/s)")
    ax.set_title(f"{result.model}: root locus")
    return ax


# -- command line ------------------------------------------------------------------------
def parse_speeds(text):
    """``"START:STOP:N"`` (N speeds, ends included) or ``"V1,V2,..."`` -> array (m/s).

    >>> parse_speeds("0:10:5")
    array([ 0. ,  2.5,  5. ,  7.5, 10. ])
    >>> parse_speeds("1,2.5")
    array([1. , 2.5])
    """
    from .errors import UsageError
    text = str(text).strip()
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) != 3:
                raise ValueError
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1 or b < a or not (math.isfinite(a) and math.isfinite(b)):
                raise ValueError
            speeds = np.linspace(a, b, n)
        else:
            speeds = np.array([float(s) for s in text.split(",") if s.strip()])
    except ValueError:
        raise UsageError(f"--speeds expects START:STOP:N (STOP >= START, N >= 1) or V1,V2,..., "
                         f"got {text!r}") from None
    if speeds.size == 0 or not np.all(np.isfinite(speeds)) or speeds.min() < 0:
        raise UsageError(f"--speeds must be finite speeds >= 0 m/s, got {text!r}")
    return speeds


def add_arguments(parser):
    """Options of ``python -m scooter stability``."""
    parser.add_argument("--model", default="scooter", choices=MODEL_NAMES,
                        help="the scooter or the Whipple benchmark bicycle")
    parser.add_argument("--speeds", default="0:15:61",
                        help="START:STOP:N or V1,V2,... in m/s (default 0:15:61)")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="change a physical parameter (SI units)")
    parser.add_argument("--output", required=True, help="write the result to FILE.npz")
    parser.add_argument("--plot", default=None,
                        help="write eigenvalues versus speed and the root locus (PNG, PDF or SVG)")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")


def run(args) -> int:
    """Run the ``stability`` command: eigenvalues, critical speeds, ``.npz`` and plot."""
    from .errors import UsageError, check_outputs
    from .parameters import parse_set
    check_outputs(output=(args.output, (".npz",)), plot=(args.plot, (".png", ".pdf", ".svg")))
    speeds = parse_speeds(args.speeds)
    if args.model == "scooter":
        changes = parse_set(args.set)
    else:
        changes = {}
        for item in args.set:
            if "=" not in item:
                raise UsageError(f"--set expects NAME=VALUE, got {item!r}")
            name, value = item.split("=", 1)
            try:
                changes[name.strip()] = float(value)
            except ValueError:
                raise UsageError(f"--set {name}: {value!r} is not a number") from None
    try:
        result = eigenvalues_vs_speed(args.model, speeds, changes, progress=not args.quiet)
    except (ValueError, RuntimeError) as exc:  # e.g. no upright equilibrium (--set k4=0)
        raise UsageError(str(exc).splitlines()[0] if str(exc) else type(exc).__name__) from None
    print(result.summary())
    result.save_npz(args.output)
    print(f"wrote {args.output}")
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.8))
        plot_eigenvalues(result, axes[0], ylim=_default_ylim(result))
        plot_root_locus(result, axes[1])
        fig.tight_layout()
        from .atomic import atomic_path
        with atomic_path(args.plot) as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        print(f"wrote {args.plot}")
    return 0


def _default_ylim(result):
    lat = [j for j, m in enumerate(result.modes) if m in ("weave", "capsize", "castering")]
    lam = result.eigenvalues[:, lat]
    top = max(10.0, np.nanmax(np.abs(lam.imag)) * 1.1, np.nanmax(lam.real) * 1.1)
    return (-top, top)
