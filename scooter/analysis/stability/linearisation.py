"""The linearised equations about steady straight running (book section 9.1).

The state matrix ``A = df/dx`` of the reduced equations by the complex step,
the ignorable states dropped after the check that nothing depends on them,
the second-order form ``M y'' + C y' + K y = 0`` and the named modes. Each
linearisation is cached on disk by content (:mod:`scooter.analysis.result_cache`:
the package's sources, the parameter values, the speed), so that the sweeps of
chapters 9 and 11 are computed once.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..result_cache import cached
from .complex_step import H_STEP
from .modes import name_in_plane, name_lateral
from .reduced import ReducedEquations
from .steady_running import STEADY_RUNNING, _parameters, get_model

__all__ = ["Linearisation", "linearise"]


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


def _equations(model_name, params, progress):
    model = get_model(model_name, progress=progress)
    values, p = _parameters(model_name, params)
    spec = STEADY_RUNNING[model_name](values)
    return model, values, spec, ReducedEquations(model, spec, p)


_TUPLES = ("state_names", "modes", "full_state_names")


def _decoded(d):
    return Linearisation(**{k: tuple(v) if k in _TUPLES else v for k, v in d.items()})


def cache_parts(model, speed, values):
    """What a linearisation's cached result is keyed by, besides the package's sources:
    the model, the speed and every parameter value (shortest reprs, which name them exactly)."""
    return [model, repr(float(speed)), sorted((k, repr(float(v))) for k, v in values.items())]


def linearise(model="scooter", speed=5.0, params=None, *, progress=True, use_cache=True,
              _equations_cache=None):
    """Linearise ``model`` about upright straight running at ``speed`` (m/s) (book section 9.1).

    Parameters
    ----------
    model : {"scooter", "benchmark-bicycle"}
    speed : float
        Forward speed ``v`` (m/s), ``>= 0``.
    params : dict or Parameters, optional
        Parameter changes (the thesis' or the benchmark's values otherwise).
    use_cache : bool
        Read and write the result in the package's cache (keyed by the package's
        sources, the parameter values and the speed); ``False`` computes it afresh.

    Returns a :class:`Linearisation`.
    """
    if not (isinstance(speed, (int, float, np.floating)) and math.isfinite(speed) and speed >= 0):
        raise ValueError(f"speed must be a finite number >= 0 m/s, got {speed!r}")
    if not (use_cache and isinstance(model, str) and model in STEADY_RUNNING):
        return _linearise(model, speed, params, progress, _equations_cache)
    values = _equations_cache[1] if _equations_cache else _parameters(model, params)[0]
    return cached("linearisation", cache_parts(model, speed, values),
                  lambda: _linearise(model, speed, params, progress, _equations_cache),
                  encode=dataclasses.asdict, decode=_decoded)


def _linearise(model, speed, params, progress, eqs):
    eqs = eqs or _equations(model, params, progress)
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
