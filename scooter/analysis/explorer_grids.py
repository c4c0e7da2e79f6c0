"""The grids the website's explorers show, computed with the package (book sections 5.7, 8.10, 9.8, 11.10).

The website has no kernel: each explorer of :mod:`scooter.faces.explorers` draws
results computed here when the book is built, on a small grid of settings, with the
numba backend. Every grid is cached on disk (:mod:`scooter.toolkit.cache`, written
atomically) under the content of the code that computes it (the computing layers'
sources and these functions' own) and of the grid, and every value is rounded to
:data:`SIGNIFICANT` digits, the precision the figures show. The results are plain
dicts of numpy arrays.

* :func:`baumgarte_data` (chapter 5): the scooter's residuals for each (alpha, beta),
  and the decay of a constraint error.
* :func:`scenario_data` (chapter 8): each scenario over its key setting.
* :func:`stability_data`, :func:`mode_shape_data` (chapter 9): the named roots versus
  speed, and the drawn mode shapes (:mod:`scooter.analysis.stability.shapes`).
* :func:`control_data` (chapter 11): the roll-rate rule over gains and speeds.
"""
from __future__ import annotations

import numpy as np

from ..toolkit.constraints import baumgarte_decay
from .result_cache import cached

__all__ = ["SIGNIFICANT", "BAUMGARTE_GRID", "SCENARIO_GRID", "SCENARIO_EVERY", "STABILITY_SPEEDS",
           "MODE_SPEEDS", "MODE_PHASES", "CONTROL_GAINS", "CONTROL_SPEEDS", "CONTROL_LOCUS_SPEEDS",
           "KICK", "MODELS", "rounded", "baumgarte_data", "scenario_data", "scenario_histories",
           "stability_data", "mode_shape_data", "control_data", "control_module", "pick"]

#: Significant digits of every plotted number (what the hover labels show).

SIGNIFICANT = 4

#: Chapter 5: alpha and beta (1/s), the run (constant speed, s).

BAUMGARTE_GRID = {"alpha": (0.0, 1.0, 5.0, 20.0, 50.0, 200.0, 500.0),
                  "beta": (0.0, 1.0, 5.0, 20.0, 50.0, 200.0, 500.0), "t_end": 2.0,
                  "decay_t_end": 1.0}

#: Chapter 8: each scenario's key setting and its grid (the thesis value among them).

SCENARIO_GRID = {
    "motor": ("torque_slope", "motor torque slope K", "N m/s", (0.5, 1.0, 2.0, 4.0, 8.0), {}),
    "brake": ("torque_slope", "brake torque slope K", "N m/s", (0.25, 0.5, 1.0, 2.0, 4.0), {}),
    "rider-pitch": ("amplitude", "rider pitch amplitude A", "rad", (0.05, 0.1, 0.2, 0.3, 0.4),
                    {"omega": 2.0}),
    "rider-roll": ("amplitude", "rider roll amplitude A", "rad", (0.01, 0.05, 0.1, 0.2, 0.5),
                   {"omega": 1.0}),
}

#: Chapter 8 plots every second output sample (0.02 s).

SCENARIO_EVERY = 2

#: Chapter 9: the speeds of the root locus (m/s) and of the mode-shape animations.

STABILITY_SPEEDS = tuple(float(v) for v in np.round(np.arange(0.0, 10.01, 0.5), 10))

MODE_SPEEDS = (1.0, 3.0, 5.0, 7.0, 10.0)

MODE_PHASES = 16

#: Chapter 11: roll-rate gains k (N m s/rad) and speeds (m/s) of the kick; the root locus

#: runs over :data:`CONTROL_LOCUS_SPEEDS`.

CONTROL_GAINS = (0.0, 10.0, 25.0, 50.0, 100.0, 200.0)

CONTROL_SPEEDS = (2.0, 3.0, 5.0, 7.0, 10.0)

CONTROL_LOCUS_SPEEDS = tuple(float(v) for v in np.round(np.arange(0.5, 10.01, 0.5), 10))

KICK = {"roll_rate": 0.05, "t_end": 4.0}

def rounded(x, sig=SIGNIFICANT):
    """``x`` rounded to ``sig`` significant digits (an array; complex parts separately)."""
    x = np.asarray(x)
    if np.iscomplexobj(x):
        return rounded(x.real, sig) + 1j * rounded(x.imag, sig)
    x = np.asarray(x, dtype=float)
    out = x.copy()
    ok = np.isfinite(x) & (x != 0)
    mag = np.floor(np.log10(np.abs(x[ok])))
    scale = 10.0 ** (sig - 1 - mag)
    out[ok] = np.round(x[ok] * scale) / scale
    return out

def _cached(kind, parts, compute, use_cache=True, functions=()):
    """``compute()``, cached by :func:`scooter.analysis.result_cache.cached` (the computing
    layers' sources, ``parts`` and the source of ``functions``, this module's data functions)."""
    return cached(kind, parts, compute, use_cache, functions)

def baumgarte_data(grid=None, use_cache=True):
    """Residuals of the scooter's constant-speed run for every (alpha, beta) of the grid (book section 5.7).

    Returns ``alpha, beta`` (1/s), ``t`` (N, s), ``holonomic`` and ``nonholonomic``
    (len(alpha), len(beta), N): the largest ``|C|`` (m or rad) and ``|B qd|`` (m/s)
    at each sample; ``decay_t`` and ``decay`` (len(alpha), len(beta), M) the
    solution ``C/C_0`` of ``C'' + 2 alpha C' + beta^2 C = 0`` from rest.
    """
    g = dict(BAUMGARTE_GRID, **(grid or {}))

    def compute():
        from ..analysis.simulate import simulate
        A, B = g["alpha"], g["beta"]
        hol, non, t = [], [], None
        for a in A:
            rh, rn = [], []
            for b in B:
                run = simulate("constant-speed", t_end=g["t_end"], alpha=float(a), beta=float(b),
                               progress=False)
                t = run.t
                rh.append(np.abs(run.residual[:, :8]).max(axis=1))
                rn.append(np.abs(run.residual[:, 8:]).max(axis=1))
            hol.append(rh)
            non.append(rn)
        td = np.linspace(0.0, g["decay_t_end"], 1001)
        decay = np.array([[baumgarte_decay(a, b, td) for b in B] for a in A])
        return {"alpha": np.array(A), "beta": np.array(B), "t": rounded(t),
                "holonomic": rounded(np.array(hol)), "nonholonomic": rounded(np.array(non)),
                "decay_t": rounded(td), "decay": rounded(decay), "t_end": g["t_end"]}

    return _cached("explorer-baumgarte", [sorted(g.items())], compute, use_cache,
                   (baumgarte_data,))

def pick(values, value):
    return int(np.argmin(np.abs(np.asarray(values, dtype=float) - value)))

def scenario_data(grid=None, use_cache=True):
    """Time histories of each scenario over its setting's grid (book section 8.10).

    Returns ``{scenario: {"setting", "label", "unit", "values", "runs"}}``, each run a
    dict of ``t`` (s), ``speed`` (m/s), ``pitch`` theta2 and ``roll`` phi2 (rad),
    ``front``, ``rear`` normal forces (N), ``fell_at`` (s or None) and ``reason``.
    """
    g = dict(SCENARIO_GRID, **(grid or {}))

    def compute():
        from ..analysis.simulate import simulate
        out = {}
        for name, (setting, label, unit, values, extra) in g.items():
            runs = []
            for v in values:
                r = simulate(name, progress=False, **{setting: float(v)}, **extra)
                runs.append(scenario_histories(r))
            out[name] = {"setting": setting, "label": label, "unit": unit,
                         "values": tuple(values), "extra": dict(extra), "runs": runs}
        return out

    return _cached("explorer-scenarios", [sorted((k, repr(v)) for k, v in g.items()), SCENARIO_EVERY],
                   compute, use_cache, (scenario_data, scenario_histories))

def scenario_histories(r, every=SCENARIO_EVERY):
    """What chapter 8's explorer plots of a run ``r``, every ``every``-th sample, rounded."""
    N = r.normal_forces[::every]
    return {"t": rounded(r.t[::every]), "speed": rounded(r["x2_d"][::every]),
            "pitch": rounded(r["theta2"][::every]), "roll": rounded(r["phi2"][::every]),
            "front": rounded(N[:, 0]), "rear": rounded(N[:, 1]),
            "fell_at": None if r.fell_at is None else float(rounded(r.fell_at)),
            "reason": r.fall_reason}

def stability_data(speeds=STABILITY_SPEEDS, use_cache=True):
    """Eigenvalues and their names at each speed, both models (book section 9.8).

    Returns ``{model: {"speeds" (N, m/s), "eigenvalues" (N, k, 1/s), "names" (N, k)}}``.
    """
    def compute():
        from ..analysis.stability.linearisation import _equations, linearise
        out = {}
        for model in ("scooter", "benchmark-bicycle"):
            eqs = _equations(model, None, False)
            lams, names = [], []
            for v in speeds:
                lin = linearise(model, float(v), progress=False, _equations_cache=eqs)
                lams.append(lin.eigenvalues)
                names.append(list(lin.modes))
            out[model] = {"speeds": np.array(speeds, dtype=float),
                          "eigenvalues": rounded(np.array(lams)), "names": np.array(names)}
        return out

    return _cached("explorer-stability", [tuple(speeds)], compute, use_cache, (stability_data,))

MODELS = (("scooter", "scooter"), ("benchmark-bicycle", "benchmark bicycle"))

_SKELETON = {
    # bodies (by name) joined by a line, and the wheels: (body, radius parameter)
    "scooter": {"frame": ("contact_rear", "7", "6", "2", "3", "4", "5", "contact_front"),
                "rider": ("2", "8"), "wheels": (("7", "RR"), ("5", "RF"))},
    "benchmark-bicycle": {"frame": ("contact_rear", "R", "B", "H", "F", "contact_front"),
                          "rider": (), "wheels": (("R", "rR"), ("F", "rF"))},
}

def _points_3d(model_name, be, q, p, names, values):
    """Drawing points (wheels as circles, frame and rider polylines) at coordinates ``q``."""
    sk = _SKELETON[model_name]
    pos = be.body_positions(q, p)
    rot = be.body_rotations(q, p)
    pts = be.points(q, p)
    bodies = list(be.model.body_names)

    def at(name):
        return np.asarray(pts[name]) if name in pts else pos[bodies.index(name)]

    frame = np.array([at(n) for n in sk["frame"]])
    rider = np.array([at(n) for n in sk["rider"]]) if sk["rider"] else np.zeros((0, 3))
    s = np.linspace(0.0, 2 * np.pi, 25)
    wheels = []
    for body, radius in sk["wheels"]:
        R = values[radius]
        c, A = pos[bodies.index(body)], rot[bodies.index(body)]
        ring = c[None, :] + (R * np.cos(s))[:, None] * A[:, 0] + (R * np.sin(s))[:, None] * A[:, 2]
        wheels.append(ring)
    return frame, rider, wheels

def mode_shape_data(speeds=MODE_SPEEDS, phases=MODE_PHASES, use_cache=True):
    """The drawn mode shapes of both models at ``speeds`` (book section 9.8).

    Returns ``{model: [mode, ...]}``, each mode a dict of ``speed`` (m/s), ``name``,
    ``eigenvalue`` (1/s), ``amplitude`` (coordinate -> rad or m) and ``frames``: per
    phase the frame and rider polylines and the wheel circles, (k, 3) arrays (m).
    """
    def compute():
        from ..analysis.stability.linearisation import _equations, linearise
        from ..analysis.stability.shapes import mode_shape
        from ..backends import get_backend
        out = {}
        for model, _label in MODELS:
            eqs = _equations(model, None, False)
            m, values, _spec, red = eqs
            # only the kinematics are evaluated: the scooter's numba build is the book's own;
            # the bicycle's would cost a cold compile of about 80 s for these few positions,
            # its readable backend about 9 s (the same expressions)
            be = get_backend("numba" if model == "scooter" else "lambdify", m, progress=False)
            p = red.p
            modes = []
            for v in speeds:
                lin = linearise(model, float(v), progress=False, _equations_cache=eqs)
                for j, lam in enumerate(lin.eigenvalues):
                    if lam.imag < 0:
                        continue
                    shape = mode_shape(lin, j, eqs, phases)
                    frames = []
                    for q in shape.q:
                        frame, rider, wheels = _points_3d(model, be, q, p, None, values)
                        frames.append({"frame": rounded(frame), "rider": rounded(rider),
                                       "wheels": [rounded(w) for w in wheels]})
                    modes.append({"speed": float(v), "name": shape.name,
                                  "eigenvalue": complex(rounded(lam)),
                                  "amplitude": shape.amplitude, "frames": frames})
            out[model] = modes
        return out

    return _cached("explorer-modes", [tuple(speeds), phases, _SKELETON], compute, use_cache,
                   (mode_shape_data, _points_3d))

def control_module():
    """The control module (kept behind one name: it is being split into several modules)."""
    from ..analysis import control
    return control

def control_data(gains=CONTROL_GAINS, speeds=CONTROL_SPEEDS, locus_speeds=CONTROL_LOCUS_SPEEDS,
                 use_cache=True):
    """Roll-rate rule over gains and speeds: closed-loop roots and the kick (book section 11.10).

    Returns ``gains`` (N m s/rad), ``speeds`` (m/s), ``locus_speeds`` (m/s),
    ``locus`` (len(gains), len(locus_speeds), 4, 1/s) the closed-loop roots,
    ``roots`` (len(gains), len(speeds), 4) those at the kick's speeds and ``runs``
    [gain][speed]: ``t`` (s), ``roll`` phi2 and ``steer`` delta (rad), ``torque``
    T_delta (N m), ``fell_at`` (s or None).
    """
    def compute():
        from ..analysis.simulate import simulate
        ctl = control_module()
        locus, roots, runs = [], [], []
        at = [pick(locus_speeds, v) for v in speeds]
        if not np.allclose(np.asarray(locus_speeds)[at], speeds):
            raise ValueError("the kick's speeds must be among the root locus' speeds")
        for k in gains:
            cl = ctl.roll_rate_design("scooter", locus_speeds, gain=float(k)).closed_loop
            locus.append(cl)
            roots.append(cl[at])
            row = []
            for v in speeds:
                r = simulate("constant-speed", speed=float(v), controller="roll-rate",
                             gain=float(k), roll_rate=KICK["roll_rate"], t_end=KICK["t_end"],
                             progress=False)
                row.append({"t": rounded(r.t), "roll": rounded(r["phi2"]),
                            "steer": rounded(r["delta"]), "torque": rounded(r.u[:, 7]),
                            "fell_at": None if r.fell_at is None else float(rounded(r.fell_at))})
            runs.append(row)
        return {"gains": np.array(gains), "speeds": np.array(speeds),
                "locus_speeds": np.array(locus_speeds), "locus": rounded(np.array(locus)),
                "roots": rounded(np.array(roots)), "runs": runs}

    return _cached("explorer-control", [tuple(gains), tuple(speeds), tuple(locus_speeds),
                                        sorted(KICK.items())], compute, use_cache,
                   (control_data, pick))
