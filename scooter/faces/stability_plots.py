"""Figures of linear stability: eigenvalues versus speed and the root locus (book section 9.3).

They draw a :class:`~scooter.analysis.stability.tracking.StabilityResult`.
"""
from __future__ import annotations

import numpy as np

__all__ = ["plot_eigenvalues", "plot_root_locus", "default_ylim"]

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


def default_ylim(result):
    """``(-top, top)``: limits of the eigenvalue plot that show the lateral roots (1/s)."""
    lat = [j for j, m in enumerate(result.modes) if m in ("weave", "capsize", "castering")]
    lam = result.eigenvalues[:, lat]
    top = max(10.0, np.nanmax(np.abs(lam.imag)) * 1.1, np.nanmax(lam.real) * 1.1)
    return (-top, top)
