"""Explorers for the static website: precomputed grids drawn by plotly (book sections 5.7, 8.10, 9.8, 11.10).

The website has no kernel, so nothing can be computed when a reader moves a
slider. Each explorer therefore runs the package itself on a small grid of
settings when the book is built (the numba backend, every grid cached on disk
by the content of the code and the settings, :mod:`scooter.toolkit.cache`), and
hands the results to plotly, whose sliders, drop-down menus and animation
frames switch between grid points in the browser. The page loads plotly's own
bundle from the site (``book/_ext/plotly_offline.py``), never a CDN.

* :func:`baumgarte_figure` (chapter 5): Baumgarte's alpha and beta -> the decay of
  a constraint error and the residuals of the scooter's run, beside the
  unstabilised one.
* :func:`scenario_figure` (chapter 8): a scenario and its key setting -> speed,
  pitch, roll and normal forces, and the fall.
* :func:`root_locus_figure` and :func:`mode_shape_figure` (chapter 9): a speed ->
  the named roots on the root locus; a mode -> the vehicle drawn in 3-D moving
  along the mode's eigenvector.
* :func:`control_figure` (chapter 11): the roll-rate gain and the speed ->
  the closed-loop roots and the response to the chapter's kick.

The grids are computed, cached and rounded by :mod:`scooter.analysis.explorer_grids`
(its ``*_data`` functions, re-exported here); the ``*_figure`` functions draw them;
the ``*_explorer`` functions give the ``<div>`` a page embeds, with a caption that says
what is precomputed.
"""
from __future__ import annotations

import base64
import html as _html
import json as _json
import math
from pathlib import Path

import numpy as np

from ..analysis.explorer_grids import (BAUMGARTE_GRID, CONTROL_GAINS,  # noqa: F401 (re-exported)
                                       CONTROL_LOCUS_SPEEDS, CONTROL_SPEEDS, KICK, MODE_PHASES,
                                       MODE_SPEEDS, MODELS, SCENARIO_EVERY, SCENARIO_GRID,
                                       SIGNIFICANT, STABILITY_SPEEDS, baumgarte_data, control_data,
                                       control_module, mode_shape_data, pick, rounded,
                                       scenario_data, scenario_histories, stability_data)
from ..analysis.stability.shapes import ANGLE_AMPLITUDE, LENGTH_AMPLITUDE

__all__ = ["SIGNIFICANT", "BAUMGARTE_GRID", "SCENARIO_GRID", "STABILITY_SPEEDS",
           "MODE_SPEEDS", "CONTROL_GAINS", "CONTROL_SPEEDS", "rounded", "plotly_js_path",
           "baumgarte_data", "baumgarte_figure", "scenario_data", "scenario_figure",
           "stability_data", "root_locus_figure", "mode_shape_data", "mode_shape_figure",
           "control_data", "control_figure", "html", "Explorer", "baumgarte_explorer",
           "scenario_explorer", "stability_explorer", "mode_shape_explorer", "control_explorer"]

_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2")

_GREY = "#999999"

# -- data helpers -------------------------------------------------------------------------

def plotly_js_path() -> Path:
    """The ``plotly.min.js`` shipped inside the plotly package (pinned in environment.txt)."""
    import plotly
    path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
    if not path.is_file():
        raise RuntimeError(f"plotly.min.js not found in the plotly package ({path})")
    return path

def _x(t):
    """The abscissa of a trace: ``x0``/``dx`` for a uniform time grid (plotly makes the x
    itself, and the page does not carry it), else ``x``."""
    t = np.asarray(t, dtype=float)
    if len(t) > 2:
        dt = (t[-1] - t[0]) / (len(t) - 1)
        if dt > 0 and np.max(np.abs(np.diff(t) - dt)) <= 1e-6 * dt:
            return {"x0": float(t[0]), "dx": float(dt)}
    return {"x": t}

def _fmt(v, unit=""):
    text = f"{v:.{SIGNIFICANT}g}"
    return f"{text} {unit}".strip()

# -- chapter 5 ----------------------------------------------------------------------------

def _slider(label, unit, values, steps, active, y=0.0, method="restyle"):
    return {"active": active, "y": y, "yanchor": "top", "x": 0.0, "len": 1.0,
            "pad": {"t": 30, "b": 10},
            "currentvalue": {"prefix": f"{label} = ", "suffix": f" {unit}", "font": {"size": 14}},
            "steps": [{"label": _fmt(v), "method": method, "args": s}
                      for v, s in zip(values, steps)]}

def _layout(fig, height):
    fig.update_annotations(font_size=12)  # the subplot titles
    fig.update_layout(height=height, margin={"l": 60, "r": 15, "t": 50, "b": 10},
                      paper_bgcolor="white", plot_bgcolor="white", font={"size": 12},
                      legend={"orientation": "h", "y": 1.0, "yanchor": "bottom", "x": 0.0,
                              "font": {"size": 11}},
                      hovermode="closest")
    axis = {"showline": True, "linecolor": "#444", "gridcolor": "#e5e5e5", "zeroline": False,
            "exponentformat": "power"}
    fig.update_xaxes(**axis)
    fig.update_yaxes(**axis)

def baumgarte_figure(data=None):
    """Chapter 5's explorer: sliders for alpha and beta (book section 5.7)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots
    d = data if data is not None else baumgarte_data()
    A, B = list(d["alpha"]), list(d["beta"])
    # the spacing keeps each panel's time axis title clear of the next panel's title
    fig = make_subplots(rows=3, cols=1, vertical_spacing=0.13, subplot_titles=(
        "decay: C'' + 2αC' + β²C = 0", "scooter: largest holonomic |C|",
        "scooter: largest nonholonomic |B q̇|"))
    floor = 1e-18
    i0, j0 = A.index(0.0), B.index(0.0)
    for row, key in ((2, "holonomic"), (3, "nonholonomic")):
        fig.add_trace(go.Scatter(**_x(d["t"]), y=d[key][i0, j0] + floor, name="no stabilisation (α = β = 0)",
                                 line={"color": _GREY, "width": 2, "dash": "dot"},
                                 legendgroup="plain", showlegend=row == 2,
                                 meta={"grid": "reference"}), row=row, col=1)
    alpha_of, beta_of = [], []
    a_init, b_init = pick(A, 50.0), pick(B, 50.0)
    for i, a in enumerate(A):
        for j, b in enumerate(B):
            on = i == a_init
            name = f"α = {_fmt(a)} 1/s, β = {_fmt(b)} 1/s"
            for row, (x, y) in enumerate(((d["decay_t"], d["decay"][i, j]),
                                          (d["t"], d["holonomic"][i, j] + floor),
                                          (d["t"], d["nonholonomic"][i, j] + floor)), start=1):
                fig.add_trace(go.Scatter(
                    **_x(x), y=y, name=name, legendgroup=name, showlegend=row == 1 and on,
                    line={"color": _COLOURS[0], "width": 2}, visible=j == b_init,
                    opacity=1.0 if on else 0.0, hoverinfo="x+y+name" if on else "skip",
                    meta={"grid": [float(a), float(b)], "panel": row}), row=row, col=1)
                alpha_of.append(i)
                beta_of.append(j)
    n_ref = 2
    ntr = n_ref + len(alpha_of)
    idx = list(range(n_ref, ntr))
    alpha_steps = []
    for i in range(len(A)):
        on = [k == i for k in alpha_of]
        alpha_steps.append([{"opacity": [1.0 if o else 0.0 for o in on],
                             "hoverinfo": ["x+y+name" if o else "skip" for o in on],
                             "showlegend": [o and (m % 3 == 0) for m, o in enumerate(on)]}, idx])
    beta_steps = [[{"visible": [k == j for k in beta_of]}, idx] for j in range(len(B))]
    _layout(fig, 1000)
    fig.update_xaxes(title_text="time t (s)")
    fig.update_yaxes(title_text="C / C₀ (-)", row=1, col=1)
    fig.update_yaxes(title_text="|C| (m or rad)", type="log", exponentformat="power", row=2, col=1,
                     range=[-17, -2])
    fig.update_yaxes(title_text="|B q̇| (m/s)", type="log", exponentformat="power", row=3, col=1,
                     range=[-17, -2])
    fig.update_layout(sliders=[_slider("α", "1/s", A, alpha_steps, a_init, y=0.0),
                               _slider("β", "1/s", B, beta_steps, b_init, y=-0.16)],
                      legend={"y": 1.05}, margin={"t": 130, "b": 250})
    return fig

# -- chapter 8 ----------------------------------------------------------------------------

_PANELS = (("speed", "forward speed ẋ₂ (m/s)"), ("pitch", "deck pitch θ₂ (rad)"),
           ("roll", "deck roll φ₂ (rad)"), ("front", "normal forces (N)"))

def scenario_figure(data=None, scenario="motor"):
    """Chapter 8's explorer: a scenario menu and a slider for its setting (book section 8.10)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots
    d = data if data is not None else scenario_data()
    names = list(d)
    fig = make_subplots(rows=4, cols=1, shared_xaxes=True, vertical_spacing=0.05)
    owner, level = [], []
    sliders = []
    for s, name in enumerate(names):
        sd = d[name]
        thesis = _thesis_index(name, sd)
        for i, (v, run) in enumerate(zip(sd["values"], sd["runs"])):
            on = i == thesis
            fell = "" if run["fell_at"] is None else f", fell at {run['fell_at']:.3g} s"
            label = f"{name}, {sd['label']} = {_fmt(v, sd['unit'])}{fell}"
            series = [("speed", 1, _COLOURS[0], "solid"), ("pitch", 2, _COLOURS[0], "solid"),
                      ("roll", 3, _COLOURS[0], "solid"), ("front", 4, _COLOURS[1], "solid"),
                      ("rear", 4, _COLOURS[0], "dash")]
            for key, row, colour, dash in series:
                fig.add_trace(go.Scatter(
                    **_x(run["t"]), y=run[key], name=label if key != "front" and key != "rear"
                    else f"{key} wheel", legendgroup=f"{name}-{i}-{key if row == 4 else ''}",
                    showlegend=key in ("speed", "front", "rear"),
                    line={"color": colour, "width": 2, "dash": dash},
                    visible=s == 0 and on, hoverinfo="x+y+name",
                    meta={"grid": [name, float(v)], "quantity": key}), row=row, col=1)
                owner.append(s)
                level.append(i)
            if run["fell_at"] is not None:
                k = len(run["t"]) - 1
                for key, row in (("speed", 1), ("pitch", 2), ("roll", 3), ("front", 4)):
                    # the run ends at the fall, the right end of the time axis: the note is
                    # written to the left of the cross, below it in the upper half of the
                    # panel (the axis is scaled to the run: above, it would be cut off)
                    y = np.asarray(run[key])
                    upper = y[k] > (np.nanmax(y) + np.nanmin(y)) / 2
                    fig.add_trace(go.Scatter(
                        x=[run["t"][k]], y=[y[k]], mode="markers+text",
                        marker={"symbol": "x", "size": 12, "color": "#000"},
                        text=[f"fell at {run['fell_at']:.3g} s" if row == 1 else ""],
                        textposition="bottom left" if upper else "top left",
                        name=f"fell: {run['reason']}",
                        showlegend=False, visible=s == 0 and on, hoverinfo="text+name",
                        meta={"grid": [name, float(v)], "quantity": "fall"}), row=row, col=1)
                    owner.append(s)
                    level.append(i)
    # only the run shown is visible (plotly skips the others: nothing of them is computed or
    # drawn); a scenario's slider is shown only with its scenario, so its steps set all traces
    everything = list(range(len(owner)))
    for s, name in enumerate(names):
        sd = d[name]
        steps = [[{"visible": [owner[k] == s and level[k] == i for k in everything]}, everything]
                 for i in range(len(sd["values"]))]
        # below the time axis' title: on a phone the long value label reaches under it
        sl = _slider(sd["label"], sd["unit"], sd["values"], steps, _thesis_index(name, sd),
                     y=-0.045)
        sl["visible"] = s == 0
        sliders.append(sl)
    buttons = []
    for s, name in enumerate(names):
        thesis = _thesis_index(name, d[name])
        vis = [owner[k] == s and level[k] == thesis for k in everything]
        show = {f"sliders[{k}].visible": k == s for k in range(len(names))}
        show[f"sliders[{s}].active"] = thesis
        buttons.append({"label": name, "method": "update", "args": [{"visible": vis}, show]})
    _layout(fig, 860)
    fig.update_layout(sliders=sliders, margin={"t": 110, "b": 130},
                      updatemenus=[{"type": "dropdown", "buttons": buttons, "active": 0,
                                    "x": -0.12, "xanchor": "left", "y": 1.1, "yanchor": "bottom",
                                    "pad": {"r": 4, "t": 4}, "font": {"size": 13}}],
                      legend={"y": 1.01})
    for row, (_key, label) in enumerate(_PANELS, start=1):
        fig.update_yaxes(title_text=label, row=row, col=1)
    fig.update_xaxes(title_text="time t (s)", row=4, col=1)
    return fig

def _thesis_index(name, sd):
    from ..models.scenarios import SCENARIOS
    sc = SCENARIOS[name]
    value = getattr(sc, sd["setting"])
    return pick(sd["values"], value)

# -- chapter 9 ----------------------------------------------------------------------------

def _root_text(name, lam):
    f = abs(lam.imag) / (2 * math.pi)
    zeta = -lam.real / abs(lam) if abs(lam) > 0 else 0.0
    if abs(lam.imag) > 0:
        return (f"{name}: μ = {lam.real:.4g} ± {abs(lam.imag):.4g}j 1/s, "
                f"ν = {f:.3g} Hz, ζ = {zeta:.3g}")
    return f"{name}: μ = {lam.real:.4g} 1/s ({'growing' if lam.real > 0 else 'decaying'})"

def root_locus_figure(data=None, speed=5.0):
    """Chapter 9's root locus: a speed slider highlights the named roots (book section 9.8)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots
    d = data if data is not None else stability_data()
    fig = make_subplots(rows=2, cols=1, vertical_spacing=0.3,
                        subplot_titles=[f"{label}, 0-10 m/s (grey)" for _, label in MODELS])
    speeds = d["scooter"]["speeds"]
    k0 = pick(speeds, speed)
    hl = []
    for row, (model, label) in enumerate(MODELS, start=1):
        md = d[model]
        lam = md["eigenvalues"]
        fig.add_trace(go.Scatter(x=lam.real.ravel(), y=lam.imag.ravel(), mode="markers",
                                 marker={"size": 4, "color": "#bbbbbb"}, name=f"{label}, 0-10 m/s",
                                 showlegend=False, hoverinfo="skip", meta={"grid": "background"}),
                      row=row, col=1)
    for row, (model, label) in enumerate(MODELS, start=1):
        md = d[model]
        for k, v in enumerate(md["speeds"]):
            lam, names = md["eigenvalues"][k], md["names"][k]
            colours = [_COLOURS[sorted(set(_all_names(d))).index(n) % len(_COLOURS)] for n in names]
            texts = [_root_text(n, z) for n, z in zip(names, lam)]
            fig.add_trace(go.Scatter(
                x=lam.real, y=lam.imag, mode="markers+text", visible=k == k0,
                marker={"size": 11, "color": colours, "line": {"width": 1, "color": "#000"}},
                # a root beyond the axes is not drawn: nor is its name (the note lists it)
                text=[n if z.imag >= 0 and _inside(z, _LOCUS_IM[model]) else ""
                      for n, z in zip(names, lam)],
                textposition=_label_positions(lam, _LOCUS_RE, _LOCUS_IM[model]),
                hovertext=texts, hoverinfo="text",
                name=f"{label} at {_fmt(v, 'm/s')}", showlegend=False,
                meta={"grid": [model, float(v)], "names": list(names)}), row=row, col=1)
            hl.append((model, k))
    nbg = 2
    steps = []
    for k, v in enumerate(speeds):
        vis = [True] * nbg + [kk == k for (_m, kk) in hl]
        notes = _root_notes(d, k)
        steps.append([{"visible": vis}, {"annotations": _subtitles(fig) + notes}])
    _layout(fig, 1250)
    for row in (1, 2):
        fig.update_xaxes(title_text="real part Re μ (1/s)", row=row, col=1)
        fig.update_yaxes(title_text="imaginary part Im μ (rad/s)", row=row, col=1)
    for row, (model, _label) in enumerate(MODELS, start=1):
        fig.update_xaxes(range=list(_LOCUS_RE), row=row, col=1)
        fig.update_yaxes(range=list(_LOCUS_IM[model]), row=row, col=1)
    base = _subtitles(fig)
    top = _slider("speed v", "m/s", speeds, steps, k0, method="update")
    top.update(y=1.0, yanchor="bottom", pad={"t": 0, "b": 40})
    fig.update_layout(annotations=base + _root_notes(d, k0), margin={"t": 130, "b": 10},
                      sliders=[top])
    return fig

#: The real axis of the root loci (1/s), and each model's imaginary axis (rad/s).
_LOCUS_RE = (-15.0, 6.0)
_LOCUS_IM = {"scooter": (-70.0, 70.0), "benchmark-bicycle": (-12.0, 12.0)}


def _inside(z, im_range, re_range=_LOCUS_RE):
    return re_range[0] <= z.real <= re_range[1] and im_range[0] <= z.imag <= im_range[1]

#: A name centred on a root this near an end of the real axis (a fraction of its length)
#: would stick out of the plot on a phone (390 px: 0.2 of the axis is about 50 px, the width
#: of "castering"): it is written on the inner side of the root instead; so is a name above
#: a root this near the top of the imaginary axis (0.1 of it is over 30 px, a line is 15).
_LABEL_EDGE = (0.2, 0.1)


def _label_positions(roots, xrange=_LOCUS_RE, yrange=(-70.0, 70.0)):
    """Above each root, but the real roots alternately above and below from left to right,
    so that the names of neighbours on the real axis do not run into each other; near an
    end of the axes ``xrange``, ``yrange`` the name stands on the inner side of its root."""
    roots = np.asarray(roots)
    out = ["top"] * len(roots)
    real = [j for j in np.argsort(roots.real, kind="stable") if roots[j].imag == 0]
    for rank, j in enumerate(real):
        out[j] = "top" if rank % 2 == 0 else "bottom"
    for j, z in enumerate(roots):
        at = (z.real - xrange[0]) / (xrange[1] - xrange[0])
        up = (z.imag - yrange[0]) / (yrange[1] - yrange[0])
        if up > 1 - _LABEL_EDGE[1]:
            out[j] = "bottom"
        side = ("right" if at < _LABEL_EDGE[0] else "left" if at > 1 - _LABEL_EDGE[0]
                else "center")
        out[j] = f"{out[j]} {side}"
    return out

def _all_names(d):
    return [n for m, _ in MODELS for n in d[m]["names"].ravel()]

def _subtitles(fig):
    return [a.to_plotly_json() for a in fig.layout.annotations if a.xref == "paper"
            and not (a.name or "").startswith("roots")][:2]

def _root_notes(d, k):
    notes = []
    for n, (model, label) in enumerate(MODELS):
        md = d[model]
        lam, names = md["eigenvalues"][k], md["names"][k]
        lines = [_root_text(nm, z) for nm, z in zip(names, lam) if z.imag >= 0]
        notes.append({"text": "<br>".join([f"<b>{label} at {_fmt(md['speeds'][k], 'm/s')}</b>"]
                                          + lines),
                      "xref": "paper", "yref": "paper", "x": 0.0, "y": 0.6 - 0.65 * n,
                      "xanchor": "left", "yanchor": "top", "align": "left", "showarrow": False,
                      "font": {"size": 10}, "bgcolor": "rgba(255,255,255,0.8)",
                      "name": f"roots-{model}"})
    return notes

def _mode_points(fr):
    """The four drawn polylines of a pose: frame, rider (none: two NaN points), wheels."""
    rider = fr["rider"] if len(fr["rider"]) else np.full((2, 3), np.nan)
    return [fr["frame"], rider] + list(fr["wheels"])


def _mode_traces(fr, colour):
    import plotly.graph_objects as go
    frame, rider, *wheels = _mode_points(fr)
    line = {"color": colour, "width": 6}
    traces = [go.Scatter3d(x=frame[:, 0], y=frame[:, 1], z=frame[:, 2],
                           mode="lines+markers", line=line, marker={"size": 3, "color": colour},
                           name="frame", hoverinfo="skip")]
    traces.append(go.Scatter3d(x=rider[:, 0], y=rider[:, 1], z=rider[:, 2], mode="lines+markers",
                               line={"color": "#2ca02c", "width": 8}, marker={"size": 5},
                               name="rider", hoverinfo="skip"))
    for w, label in zip(wheels, ("rear wheel", "front wheel")):
        traces.append(go.Scatter3d(x=w[:, 0], y=w[:, 1], z=w[:, 2], mode="lines",
                                   line={"color": "#222", "width": 5}, name=label,
                                   hoverinfo="skip"))
    return traces


def _typed(a):
    """A float array as plotly's typed-array JSON (what ``Figure.to_dict`` makes of one)."""
    return {"dtype": "f8",
            "bdata": base64.b64encode(np.ascontiguousarray(a, dtype="<f8").tobytes()).decode()}

def _mode_label(mode):
    lam = mode["eigenvalue"]
    if abs(lam.imag) > 0:
        f = abs(lam.imag) / (2 * math.pi)
        zeta = -lam.real / abs(lam)
        return f"v = {mode['speed']:g} m/s: {mode['name']}, {f:.3g} Hz, ζ = {zeta:.3g}"
    return f"v = {mode['speed']:g} m/s: {mode['name']}, μ = {lam.real:.3g} 1/s"

def mode_shape_figure(data=None, model="benchmark-bicycle", start=("weave", 5.0), cycles=3):
    """Chapter 9's mode-shape animation: a menu of speeds and modes (book section 9.8).

    Choosing an entry plays ``cycles`` cycles of the mode shape (plotly frames);
    a grey copy shows the upright reference. Returns the figure as plotly's JSON dict:
    its hundreds of frames are written as data (as ``go.Frame`` objects, validated one by
    one, they took 3 s of the build).
    """
    import plotly.graph_objects as go
    d = data if data is not None else mode_shape_data()
    modes = d[model]
    first = next((k for k, m in enumerate(modes) if m["name"] == start[0]
                  and abs(m["speed"] - start[1]) < 1e-9), 0)
    # a frame carries only the coordinates: plotly keeps the traces' styles
    frames = [{"name": f"m{k}-p{ph}", "traces": list(range(4)),
               "data": [{"type": "scatter3d", "x": _typed(p[:, 0]), "y": _typed(p[:, 1]),
                         "z": _typed(p[:, 2])} for p in _mode_points(fr)]}
              for k, m in enumerate(modes) for ph, fr in enumerate(m["frames"])]
    ref_frame = modes[first]["frames"][0]
    data0 = _mode_traces(modes[first]["frames"][0], _COLOURS[0])
    allpts = np.concatenate([np.concatenate([fr["frame"]] + fr["wheels"])
                             for m in modes for fr in m["frames"]])
    lo, hi = np.nanmin(allpts, axis=0), np.nanmax(allpts, axis=0)
    centre, half = (lo + hi) / 2, max(hi - lo) / 2 + 0.05
    # the upright reference, grey: the first frame of a real mode at phase 0 is the reference
    upright = next((m["frames"][0] for m in modes if m["eigenvalue"].imag == 0), ref_frame)
    ref = _mode_traces(upright, "#cccccc")
    for tr in ref:
        tr.update(line={"color": "#cccccc", "width": 3}, name="upright (reference)",
                  showlegend=False)
    fig = go.Figure(data=data0 + ref)
    play = {"frame": {"duration": 70, "redraw": True}, "mode": "immediate",
            "transition": {"duration": 0}, "fromcurrent": False}
    buttons = [{"label": _mode_label(m), "method": "animate",
                "args": [[f"m{k}-p{ph}" for _ in range(cycles) for ph in range(len(m["frames"]))],
                         play]} for k, m in enumerate(modes)]
    fig.update_layout(
        height=520, margin={"l": 0, "r": 0, "t": 60, "b": 0}, paper_bgcolor="white",
        showlegend=False,
        updatemenus=[{"type": "dropdown", "buttons": buttons, "active": first, "x": 0.0,
                      "xanchor": "left", "y": 1.0, "yanchor": "bottom", "font": {"size": 12}},
                     {"type": "buttons", "showactive": False, "x": 1.0, "xanchor": "right",
                      "y": 1.0, "yanchor": "bottom", "font": {"size": 12},
                      "buttons": [{"label": "stop",
                                   "method": "animate",
                                   "args": [[None], {"frame": {"duration": 0, "redraw": False},
                                                     "mode": "immediate"}]}]}],
        scene={"xaxis": {"title": {"text": "x (m)"}, "range": [centre[0] - half, centre[0] + half]},
               "yaxis": {"title": {"text": "y (m)"}, "range": [centre[1] - half, centre[1] + half]},
               "zaxis": {"title": {"text": "z (m)"}, "range": [max(lo[2] - 0.05, -0.05),
                                                               max(lo[2] - 0.05, -0.05) + 2 * half]},
               "aspectmode": "cube", "camera": {"eye": {"x": -1.3, "y": -1.5, "z": 0.7}}})
    return dict(fig.to_dict(), frames=frames)

# -- chapter 11 ---------------------------------------------------------------------------

def control_figure(data=None, gain=50.0, speed=5.0):
    """Chapter 11's explorer: sliders for the roll-rate gain and the speed (book section 11.10)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots
    d = data if data is not None else control_data()
    G, V = list(d["gains"]), list(d["speeds"])
    g0, v0 = pick(G, gain), pick(V, speed)
    fig = make_subplots(rows=3, cols=1, vertical_spacing=0.13, row_heights=[0.44, 0.28, 0.28],
                        subplot_titles=("closed loop: 0.5-10 m/s grey, at v red",
                                        f"deck roll after a kick φ̇₂(0) = {KICK['roll_rate']} rad/s",
                                        "steer torque"))
    gain_of, speed_of = [], []
    for i, k in enumerate(G):
        lam = d["locus"][i]
        fig.add_trace(go.Scatter(
            x=lam.real.ravel(), y=lam.imag.ravel(), mode="markers", visible=i == g0,
            marker={"size": 5, "color": "#bbbbbb"}, name=f"k = {_fmt(k)}: 0.5-10 m/s",
            showlegend=False, hoverinfo="skip", meta={"grid": [float(k)], "quantity": "locus"}),
            row=1, col=1)
        gain_of.append(i)
        speed_of.append(None)
        for j, v in enumerate(V):
            on = j == v0
            run = d["runs"][i][j]
            roots = d["roots"][i, j]
            stable = bool(np.all(roots.real < 0))
            name = (f"k = {_fmt(k, 'N m s/rad')}, v = {_fmt(v, 'm/s')}: "
                    f"{'stable' if stable else 'unstable'}"
                    + ("" if run["fell_at"] is None else f", fell at {run['fell_at']:.3g} s"))
            texts = [_root_text("closed loop", z) for z in roots]
            for row, x, y, kw in (
                    (1, roots.real, roots.imag, {"mode": "markers", "hovertext": texts,
                                                 "marker": {"size": 11, "color": _COLOURS[1],
                                                            "line": {"width": 1, "color": "#000"}}}),
                    (2, run["t"], run["roll"], {"line": {"color": _COLOURS[0], "width": 2}}),
                    (3, run["t"], run["torque"], {"line": {"color": _COLOURS[0], "width": 2}})):
                q = ("roots", "roll", "torque")[row - 1]
                fig.add_trace(go.Scatter(
                    x=x, y=y, name=name, visible=i == g0, opacity=1.0 if on else 0.0,
                    showlegend=on and row == 2,
                    hoverinfo=("text" if row == 1 else "x+y+name") if on else "skip",
                    meta={"grid": [float(k), float(v)], "quantity": q}, **kw), row=row, col=1)
                gain_of.append(i)
                speed_of.append(j)
    n = len(gain_of)
    pairs = [k for k in range(n) if speed_of[k] is not None]
    gain_steps = [[{"visible": [gain_of[k] == i for k in range(n)]}, list(range(n))]
                  for i in range(len(G))]
    speed_steps = []
    for j in range(len(V)):
        on = [speed_of[k] == j for k in pairs]
        speed_steps.append([{"opacity": [1.0 if o else 0.0 for o in on],
                             "hoverinfo": [("text" if fig.data[k].meta["quantity"] == "roots"
                                            else "x+y+name") if o else "skip"
                                           for k, o in zip(pairs, on)],
                             "showlegend": [o and fig.data[k].meta["quantity"] == "roll"
                                            for k, o in zip(pairs, on)]}, pairs])
    _layout(fig, 900)
    fig.update_xaxes(title_text="real part Re μ (1/s)", range=[-20, 5], row=1, col=1)
    fig.update_yaxes(title_text="Im μ (rad/s)", row=1, col=1)
    fig.update_xaxes(title_text="time t (s)", row=2, col=1)
    fig.update_xaxes(title_text="time t (s)", row=3, col=1)
    fig.update_yaxes(title_text="φ₂ (rad)", row=2, col=1)
    fig.update_yaxes(title_text="T_δ (N m)", row=3, col=1)
    # the legend (the run shown) above the first subplot's title, the sliders below the last
    # axis title: on a phone the long legend line and the title would overlap
    fig.update_layout(sliders=[_slider("gain k", "N m s/rad", G, gain_steps, g0, y=-0.05),
                               _slider("speed v", "m/s", V, speed_steps, v0, y=-0.21)],
                      legend={"y": 1.05}, margin={"t": 110, "b": 290})
    return fig

# -- embedding ----------------------------------------------------------------------------

class Explorer(str):
    """The HTML of an explorer (what a book cell shows); ``_repr_html_`` for Jupyter."""

    def _repr_html_(self):
        return str(self)

def _float32(obj):
    """``obj`` (a figure's dict) with its float64 arrays (plotly's typed-array specs
    ``{dtype, bdata}``) as float32: half the bytes, and still 7 significant digits where the
    figures show :data:`SIGNIFICANT` (the grids are rounded to them)."""
    if isinstance(obj, dict):
        if obj.get("dtype") == "f8" and isinstance(obj.get("bdata"), str) and len(obj) == 2:
            v = np.frombuffer(base64.b64decode(obj["bdata"]), dtype="<f8").astype("<f4")
            return {"dtype": "f4", "bdata": base64.b64encode(v.tobytes()).decode("ascii")}
        return {k: _float32(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_float32(v) for v in obj]
    return obj

#: The plotly config of every explorer.
_CONFIG = {"responsive": True, "displaylogo": False, "scrollZoom": False,
           "modeBarButtonsToRemove": ["toImage", "select2d", "lasso2d"]}

def html(fig, div_id, note):
    """The ``<div>`` of ``fig`` (a plotly figure or its JSON dict) with a caption ``note``,
    drawn once the page has loaded.

    The figure travels as JSON (``<script type="application/json">``, which the browser
    does not run as a script) beside an empty ``plotly-graph-div``; the book's
    ``plotly_offline`` extension loads plotly.js after the page's load event and hands the
    figure to ``Plotly.newPlot`` when the reader comes near it (the page's text and math do
    not wait for the library and the drawing).
    """
    import plotly.io as pio
    fig = fig if isinstance(fig, dict) else fig.to_dict()     # a figure, or its JSON dict
    spec = pio.to_json(_float32(fig), validate=False).replace("</", "<\\/")  # never ends the <script>
    height = fig["layout"].get("height") or 450
    config = _json.dumps(_CONFIG)
    return Explorer(f'<div class="scooter-explorer" id="{div_id}-box">'
                    f'<p class="scooter-explorer-note">{_html.escape(note)}</p>'
                    f'<div style="height:{height}px; width:100%;">'
                    f'<div id="{div_id}" class="plotly-graph-div" style="height:100%; width:100%;">'
                    f'</div></div>'
                    f'<script type="application/json" class="scooter-explorer-figure" '
                    f'data-div="{div_id}" data-config="{_html.escape(config)}">{spec}</script></div>')

def _values(vs, unit):
    return ", ".join(_fmt(v) for v in vs) + f" {unit}"

_NOTHING_LIVE = ("Moving a control switches between the stored results; nothing is computed in "
                 f"your browser. Numbers to {SIGNIFICANT} significant digits.")

def baumgarte_explorer():
    """Chapter 5's explorer as the HTML a page embeds (book section 5.7)."""
    d = baumgarte_data()
    n = len(d["alpha"]) * len(d["beta"])
    note = (f"Precomputed when this page was built: {n} runs of the scooter, {d['t_end']:g} s at "
            f"constant speed with the numba backend, one for every pair of α in "
            f"{_values(d['alpha'], '1/s')} and β in {_values(d['beta'], '1/s')}, and the decay "
            "C/C₀ from rest for each pair. The sliders name the grid point shown (also in the "
            "legend); the dotted grey run is the unstabilised one. " + _NOTHING_LIVE)
    return html(baumgarte_figure(d), "explorer-baumgarte", note)

def scenario_explorer():
    """Chapter 8's explorer as the HTML a page embeds (book section 8.10)."""
    d = scenario_data()
    parts = []
    for name, sd in d.items():
        extra = "".join(f", {k} = {v:g}" for k, v in sd["extra"].items())
        parts.append(f"{name}: {sd['label']} in {_values(sd['values'], sd['unit'])}{extra}")
    n = sum(len(sd["values"]) for sd in d.values())
    note = (f"Precomputed when this page was built: {n} runs with the numba backend "
            f"(the thesis' settings otherwise), {'; '.join(parts)} (rad/s for ω). The menu "
            "chooses the scenario, the slider its setting; the legend names the run shown and "
            "a cross marks where it fell, if it did. " + _NOTHING_LIVE)
    return html(scenario_figure(d), "explorer-scenarios", note)

def stability_explorer():
    """Chapter 9's root-locus explorer as the HTML a page embeds (book section 9.8)."""
    d = stability_data()
    v = d["scooter"]["speeds"]
    note = (f"Precomputed when this page was built: the linearisation of both models at "
            f"{len(v)} speeds from {v[0]:g} to {v[-1]:g} m/s. The slider chooses the speed; "
            "the coloured roots are those at that speed, named, with their frequency "
            "ν = |Im μ|/2π and damping ratio ζ = −Re μ/|μ| listed under each plot (tap a root "
            "for its values). " + _NOTHING_LIVE)
    return html(root_locus_figure(d), "explorer-stability", note)

def mode_shape_explorer(model="benchmark-bicycle", start=("weave", 5.0)):
    """Chapter 9's mode-shape animation as the HTML a page embeds (book section 9.8)."""
    d = mode_shape_data()
    speeds = sorted({m["speed"] for m in d[model]})
    label = dict(MODELS)[model]
    note = (f"The {label}, precomputed when this page was built: every mode at "
            f"{_values(speeds, 'm/s')}, drawn at {MODE_PHASES} phases of one cycle along the "
            "real part of its eigenvector (roll, steer, yaw, lateral position"
            + (", pitch, suspensions" if model == "scooter" else "")
            + f"; the largest angle {ANGLE_AMPLITUDE:g} rad or the largest length "
            f"{LENGTH_AMPLITUDE:g} m, without its growth or decay). Choose a speed and a mode "
            "in the menu: it plays three cycles; grey is the upright reference. Wheels are "
            "drawn as circles, the bodies as a line through their centres of mass and the "
            "contact points. Nothing is computed in your browser.")
    return html(mode_shape_figure(d, model, start), f"explorer-modes-{model}", note)

def control_explorer():
    """Chapter 11's explorer as the HTML a page embeds (book section 11.10)."""
    d = control_data()
    note = (f"Precomputed when this page was built: the roll-rate rule for gains k in "
            f"{_values(d['gains'], 'N m s/rad')} (k = 0 is the open loop): its closed-loop "
            f"roots at {len(d['locus_speeds'])} speeds from {d['locus_speeds'][0]:g} to "
            f"{d['locus_speeds'][-1]:g} m/s, and the nonlinear run after the chapter's kick "
            f"(φ̇₂(0) = {KICK['roll_rate']:g} rad/s, {KICK['t_end']:g} s, numba backend) at "
            f"{_values(d['speeds'], 'm/s')}. The sliders choose k and v; the legend names the "
            "run and whether the closed loop is stable. " + _NOTHING_LIVE)
    return html(control_figure(d), "explorer-control", note)
