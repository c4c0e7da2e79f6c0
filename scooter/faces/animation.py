"""3-D animation of the scooter from a simulation result (book chapter 8).

The drawing follows the model's geometry (:mod:`scooter.models.model`): body CGs from
``result.r`` and rotation matrices from ``result.rotations`` (bodies 2..8).

* deck (body 2): a box in the deck frame, from the swing-arm pivot
  ``r2 + A2 (-(xB - d), 0, 0)`` to the stem;
* rear swing arm (6): the line from the pivot to the rear-wheel centre ``r7``;
* stem and handlebar (3): a tube along the steer axis ``z3`` through ``r3``
  with a T-bar along ``y3`` at the top (it turns with the steer angle delta);
* front slider (4): the lower tube from above ``r4`` down to the wheel centre ``r5``;
* wheels (5, 7): the toroidal tyre as its tread circle (radius ``R + e``), its
  two side circles (radius ``R`` at ``y = +-e``) and the rim (``R - e``), in the
  wheel's x-z plane, with four spokes; the red spoke turns with the wheel;
* rider (8): a stick figure from the feet ``r2 + A2 (-L, 0, 0)`` along ``z8``
  (stature 1.785 m, CG marked at ``H``), arms to the handlebar, a head;
* the two contact points and their tracks on the ground, a ground grid;
* a camera that follows ``(x2, y2)`` and a time stamp.

Frames are resampled from the result at ``fps`` (the nearest output sample of
each frame time), so the file size depends on the duration and ``fps``, not on
the integrator's output rate. A 10 s run at 12 fps and 72 dpi is 121 frames:
1.8 MB as a self-contained HTML player (the ``to_jshtml`` page, with the frames
as 64-colour PNGs), which plays in the static book without a kernel.

At real-time playback a wheel turns faster than the frames can show (5 m/s is
about 40 rad/s, over 3 rad between frames at 12 fps), so the spoke mark
strobes; ``playback=0.1`` (slow motion) lets the eye follow it.

Command line: ``python -m scooter animate SCENARIO [simulate options]
--output FILE.{html,gif,mp4} [--fps N]``.
"""
from __future__ import annotations

import math
import re
import shutil
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, HTMLWriter, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from ..toolkit.atomic import atomic_path, write_text

__all__ = ["ScooterScene", "frame_indices", "animate", "to_html", "save", "AnimationHTML",
           "add_arguments", "run", "STATURE", "FORMATS"]

STATURE = 1.785          # m, rider's stature (anthropometric subject 2 of the thesis)
FORMATS = ("html", "gif", "mp4")
_B = {name: i for i, name in enumerate(("2", "3", "4", "5", "6", "7", "8"))}

# Drawing dimensions not in the model (m): only for the picture.
DECK_HALF_WIDTH = 0.075
DECK_THICKNESS = 0.035
STEM_BELOW = 0.45        # stem tube below r3 along -z3
STEM_ABOVE = 0.35        # handlebar height above r3 along z3
HANDLEBAR_HALF = 0.27
SLIDER_ABOVE = 0.15      # slider tube above r4 along z3


#: Most frames an animation may have (issue 22.12): 100 s of real time at 20 fps.
MAX_FRAMES = 2000


def frame_indices(t, fps, playback=1.0):
    """Indices into ``t`` of the frames at ``fps`` (frames per second of playback).

    ``playback`` is simulated seconds per second of playback (1 is real time,
    0.25 slow motion). Frame k shows the output sample nearest to
    ``t[0] + k playback / fps``; the last sample (the end, or the fall) is
    always the last frame.

    >>> frame_indices(np.arange(0, 1.001, 0.01), fps=4).tolist()
    [0, 25, 50, 75, 100]
    """
    t = np.asarray(t, dtype=float)
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and 0 < fps <= 60):
        raise ValueError(f"fps must be a number in (0, 60], got {fps!r}")
    if not (isinstance(playback, (int, float)) and math.isfinite(playback) and 0 < playback <= 10):
        raise ValueError("playback must be a number in (0, 10] (simulated s per s), "
                         f"got {playback!r}")
    dt = playback / fps
    n = int(math.floor((t[-1] - t[0]) / dt + 1e-9)) + 1
    if n > MAX_FRAMES:
        raise ValueError(f"the animation would have {n} frames; at most {MAX_FRAMES} "
                         "(raise playback or lower fps)")
    times = t[0] + dt * np.arange(n)
    idx = np.clip(np.searchsorted(t, times), 0, len(t) - 1)
    prev = np.clip(idx - 1, 0, len(t) - 1)
    idx = np.where(np.abs(t[prev] - times) <= np.abs(t[idx] - times), prev, idx)
    if idx[-1] != len(t) - 1 and t[-1] - t[idx[-1]] > 1e-9:
        idx = np.append(idx, len(t) - 1)
    return idx


def _circle(n=40):
    s = np.linspace(0.0, 2 * np.pi, n + 1)
    return np.cos(s), np.sin(s)


class ScooterScene:
    """A 3-D matplotlib figure of the scooter that can show any output sample.

    Parameters
    ----------
    result : SimulationResult
    figsize : (float, float)
        Inches.
    window : (float, float, float)
        Extent of the moving camera box along x, y, z (m).
    elev, azim : float
        Viewing angles (degrees, matplotlib's convention).

    ``scene.draw(k)`` updates every artist to sample ``k``; ``scene.fig`` is the figure.
    """

    def __init__(self, result, figsize=(7.0, 5.0), window=(2.6, 1.8, 2.0), elev=18.0, azim=-62.0):
        self.result = result
        p = result.params
        self.p = p
        self.window = window
        self.fig = Figure(figsize=figsize)
        FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_axes((0.0, 0.0, 1.0, 0.93), projection="3d")
        ax.view_init(elev=elev, azim=azim)
        ax.set_box_aspect(window, zoom=1.15)
        ax.grid(False)
        ax.set_xlabel("x (m)", labelpad=-2, fontsize=10)
        ax.set_ylabel("y (m)", labelpad=-2, fontsize=10)
        ax.set_zlabel("z (m)", labelpad=-2, fontsize=10)
        ax.tick_params(labelsize=9, pad=0)
        ax.set_zlim(0.0, window[2])
        self._cx, self._cy = _circle()
        s = result.scenario
        title = f"{s.name}: {s.description}"
        self.fig.text(0.02, 0.965, title, fontsize=11)
        self.stamp = self.fig.text(0.02, 0.925, "", fontsize=11, family="monospace")
        self.note = self.fig.text(0.02, 0.885, "", fontsize=10, color="tab:red")
        # Ground grid: a fixed number of lines moved with the camera.
        self.grid_step = 0.5
        nx = int(window[0] / self.grid_step) + 2
        ny = int(window[1] / self.grid_step) + 2
        kw = dict(color="0.7", lw=0.6)
        self.grid_x = [ax.plot([], [], [], **kw)[0] for _ in range(nx)]
        self.grid_y = [ax.plot([], [], [], **kw)[0] for _ in range(ny)]
        # Ground tracks of the contact points (clipped to the camera box).
        self.track_f = ax.plot([], [], [], color="tab:red", lw=1, axlim_clip=True)[0]
        self.track_r = ax.plot([], [], [], color="tab:blue", lw=1, axlim_clip=True)[0]
        self.contacts = ax.plot([], [], [], "o", color="k", ms=4, label="contact points")[0]
        # Bodies.
        self.deck = Poly3DCollection([], facecolor="0.35", edgecolor="k", linewidths=0.6,
                                     alpha=0.85)
        ax.add_collection3d(self.deck)
        self.swing_arm = ax.plot([], [], [], color="tab:purple", lw=3)[0]
        self.neck = ax.plot([], [], [], color="0.2", lw=3)[0]
        self.stem = ax.plot([], [], [], color="0.2", lw=3)[0]
        self.handlebar = ax.plot([], [], [], color="0.2", lw=3, solid_capstyle="round")[0]
        self.slider = ax.plot([], [], [], color="tab:orange", lw=2.5)[0]
        self.wheels = {}
        for body in ("5", "7"):
            self.wheels[body] = dict(
                tread=ax.plot([], [], [], color="k", lw=1.6)[0],
                sides=[ax.plot([], [], [], color="0.3", lw=0.7)[0] for _ in range(2)],
                rim=ax.plot([], [], [], color="0.5", lw=0.8)[0],
                spokes=ax.plot([], [], [], color="0.5", lw=0.8)[0],
                mark=ax.plot([], [], [], color="tab:red", lw=2.2)[0],
            )
        self.rider_body = ax.plot([], [], [], color="tab:green", lw=4, solid_capstyle="round")[0]
        self.rider_arms = ax.plot([], [], [], color="tab:green", lw=2)[0]
        self.rider_head = ax.plot([], [], [], "o", color="tab:green", ms=11)[0]
        self.rider_cg = ax.plot([], [], [], "o", color="k", ms=4, mfc="yellow")[0]

    # -- geometry ----------------------------------------------------------------------
    def _deck_faces(self, r2, A2):
        p = self.p
        x0 = -(p.xB - p.d) - 0.04
        x1 = (p.xH - p.xB) + STEM_BELOW * math.sin(p["lambda"]) - 0.02
        w, h = DECK_HALF_WIDTH, DECK_THICKNESS / 2
        c = np.array([[x, y, z] for x in (x0, x1) for y in (-w, w) for z in (-h, h)])
        g = r2 + c @ A2.T
        faces = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
        return [g[list(f)] for f in faces]

    def _wheel(self, art, centre, A, R, e):
        cx, cy = self._cx, self._cy

        def ring(rho, y):
            local = np.stack([rho * cx, np.full_like(cx, y), rho * cy], axis=1)
            return centre + local @ A.T

        _set(art["tread"], ring(R + e, 0.0))
        _set(art["sides"][0], ring(R, e))
        _set(art["sides"][1], ring(R, -e))
        _set(art["rim"], ring(R - e, 0.0))
        spokes = []
        for ang in (math.pi / 2, math.pi, 3 * math.pi / 2):
            tip = centre + A @ np.array([(R - e) * math.cos(ang), 0.0, (R - e) * math.sin(ang)])
            spokes += [centre, tip, [np.nan] * 3]
        _set(art["spokes"], np.array(spokes))
        _set(art["mark"], np.array([centre, centre + A @ np.array([R + e, 0.0, 0.0])]))

    def draw(self, k):
        """Update every artist to output sample ``k``; returns the artists."""
        res, p = self.result, self.p
        r = res.r[k]
        A = res.rotations[k]
        r2, A2 = r[_B["2"]], A[_B["2"]]
        r3, A3 = r[_B["3"]], A[_B["3"]]
        r4, r5, r7, r8 = r[_B["4"]], r[_B["5"]], r[_B["7"]], r[_B["8"]]
        A8 = A[_B["8"]]
        x2, y2 = r2[0], r2[1]
        ax = self.ax
        wx, wy, _wz = self.window
        ax.set_xlim(x2 - wx / 2, x2 + wx / 2)
        ax.set_ylim(y2 - wy / 2, y2 + wy / 2)
        # ground grid
        g = self.grid_step
        x0 = math.floor((x2 - wx / 2) / g) * g
        for i, line in enumerate(self.grid_x):
            xv = x0 + (i + 1) * g
            _set(line, np.array([[xv, y2 - wy / 2, 0.0], [xv, y2 + wy / 2, 0.0]]))
        y0 = math.floor((y2 - wy / 2) / g) * g
        for i, line in enumerate(self.grid_y):
            yv = y0 + (i + 1) * g
            _set(line, np.array([[x2 - wx / 2, yv, 0.0], [x2 + wx / 2, yv, 0.0]]))
        # contact points and tracks
        _set(self.track_f, res.contact[: k + 1, 0])
        _set(self.track_r, res.contact[: k + 1, 1])
        _set(self.contacts, res.contact[k])
        # deck, swing arm, stem, handlebar, slider
        self.deck.set_verts(self._deck_faces(r2, A2))
        pivot = r2 + A2 @ np.array([-(p.xB - p.d), 0.0, 0.0])
        _set(self.swing_arm, np.array([pivot, r7]))
        z3, y3 = A3[:, 2], A3[:, 1]
        stem_low = r3 - STEM_BELOW * z3
        top = r3 + STEM_ABOVE * z3
        deck_front = r2 + A2 @ np.array([(p.xH - p.xB) + STEM_BELOW * math.sin(p["lambda"]) - 0.05,
                                         0.0, DECK_THICKNESS / 2])
        _set(self.neck, np.array([deck_front, stem_low]))
        _set(self.stem, np.array([stem_low, top]))
        grips = [top - HANDLEBAR_HALF * y3, top + HANDLEBAR_HALF * y3]
        _set(self.handlebar, np.array(grips))
        _set(self.slider, np.array([r4 + SLIDER_ABOVE * z3, r4, r5]))
        # wheels
        self._wheel(self.wheels["5"], r5, A[_B["5"]], p.RF, p.eF)
        self._wheel(self.wheels["7"], r7, A[_B["7"]], p.RR, p.eR)
        # rider: feet on the deck, along z8; CG at H
        feet = r2 + A2 @ np.array([-p.L, 0.0, DECK_THICKNESS / 2])
        z8, y8 = A8[:, 2], A8[:, 1]
        neck = feet + 0.86 * STATURE * z8
        head = feet + 0.93 * STATURE * z8
        shoulders = feet + 0.80 * STATURE * z8
        _set(self.rider_body, np.array([feet, neck]))
        sl, sr = shoulders + 0.19 * y8, shoulders - 0.19 * y8
        _set(self.rider_arms, np.array([grips[1], sl, sr, grips[0]]))
        _set(self.rider_head, head[None, :])
        _set(self.rider_cg, r8[None, :])
        # time stamp
        t = res.t[k]
        # the speed over the ground (horizontal velocity of the deck point), whatever the heading
        v = float(np.hypot(res.qd[k, 0], res.qd[k, 1]))
        text = f"t = {t:5.2f} s   speed {v:5.2f} m/s ({v * 3.6:4.1f} km/h)"
        u = getattr(res, "u", None)
        if u is not None and u.shape[1] > 7 and np.any(u[:, 7] != 0):  # a steering rider
            text += f"  delta {res.q[k, 10]:+.3f} rad  T {u[k, 7]:+5.2f} N m"
        self.stamp.set_text(text)
        fell = res.fell_at is not None and t >= res.fell_at - 1e-9
        self.note.set_text(f"stopped at t = {res.fell_at:.3f} s: {res.fall_reason}" if fell else "")
        return self.fig.get_children()


def _set(line, pts):
    pts = np.asarray(pts, dtype=float).reshape(-1, 3)
    line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])


def animate(result, fps=12, playback=1.0, figsize=(7.0, 5.0), **scene_kw):
    """A :class:`matplotlib.animation.FuncAnimation` of ``result`` at ``fps``.

    ``playback`` is simulated seconds per second of playback. The animation's
    ``frame_indices`` attribute holds the output samples shown, one per frame.
    """
    idx = frame_indices(result.t, fps, playback)
    scene = ScooterScene(result, figsize=figsize, **scene_kw)
    scene.draw(int(idx[0]))
    anim = FuncAnimation(scene.fig, lambda k: scene.draw(int(k)), frames=list(idx),
                         interval=1000.0 / fps, blit=False, repeat=True, cache_frame_data=False)
    anim.frame_indices = idx
    anim.scene = scene
    return anim


class _PaletteHTMLWriter(HTMLWriter):
    """:class:`~matplotlib.animation.HTMLWriter` embedding palette PNGs (``colors`` colours).

    Line drawings lose nothing visible with 64 colours and the frames shrink about
    three times, which keeps a 10 s player small enough for the static book.
    """

    def __init__(self, *args, colors=64, **kwargs):
        super().__init__(*args, **kwargs)
        self.colors = colors

    def grab_frame(self, **savefig_kwargs):
        if not self.embed_frames or not hasattr(self, "_saved_frames"):
            return super().grab_frame(**savefig_kwargs)
        import base64
        from io import BytesIO

        from PIL import Image
        if self._hit_limit:
            return
        raw = BytesIO()
        self.fig.savefig(raw, format="png", dpi=self.dpi, **savefig_kwargs)
        raw.seek(0)
        img = Image.open(raw).convert("RGB").quantize(colors=self.colors, dither=Image.Dither.NONE)
        out = BytesIO()
        img.save(out, format="png", optimize=True)
        data = base64.encodebytes(out.getvalue()).decode("ascii")
        self._total_bytes += len(data)
        if self._total_bytes >= self._bytes_limit:
            limit = self._bytes_limit / 2**20
            raise ValueError(f"the animation exceeds its size limit of {limit:.0f} "
                             "MB; lower fps, dpi or the duration")
        self._saved_frames.append(data)


class AnimationHTML(str):
    """HTML text of a self-contained JavaScript player; displays itself in Jupyter."""

    def _repr_html_(self):
        return str(self)


#: The element id of matplotlib's player (``uuid4().hex``).
_PLAYER_ID = re.compile(r'<img id="_anim_img([0-9a-f]{32})">')


class _Unkeyable(TypeError):
    """A value whose content the player's key cannot name (its repr would be its address)."""


def _feed(h, value):
    """Hash the content of ``value``: arrays by their bytes, dataclasses field by field, a
    controller by its description and compiled block, parameters by their values."""
    import dataclasses
    if isinstance(value, np.ndarray):
        h.update(f"{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        h.update(type(value).__qualname__.encode())
        for f in dataclasses.fields(value):
            h.update(f"\0{f.name}=".encode())
            _feed(h, getattr(value, f.name))
    elif isinstance(value, dict):
        for k in sorted(value, key=str):
            h.update(f"\0{k!r}:".encode())
            _feed(h, value[k])
    elif isinstance(value, (list, tuple)):
        h.update(f"{type(value).__name__}{len(value)}".encode())
        for v in value:
            _feed(h, v)
    elif value is None or isinstance(value, (str, int, float, complex, np.generic)):
        h.update(repr(value).encode())
    elif hasattr(value, "describe"):                     # a controller (models.control_law)
        h.update(type(value).__qualname__.encode())
        _feed(h, value.describe())
        block = value.compiled() if hasattr(value, "compiled") else None
        _feed(h, None if block is None else np.asarray(block))
    elif hasattr(value, "as_dict"):                      # the scooter's Parameters
        h.update(type(value).__qualname__.encode())
        _feed(h, value.as_dict())
    else:
        raise _Unkeyable(type(value).__qualname__)


def _player_key(result, options):
    """The content key of a player, or None: every array and setting of ``result`` (not its
    ``meta``: the wall time, the step counts, which the picture does not show), the drawing
    options, this module's source and the versions of the libraries that draw and encode the
    frames. None when a setting has no content to name (the player is then drawn afresh)."""
    import dataclasses
    import hashlib
    import inspect
    from importlib import metadata
    h = hashlib.sha256(inspect.getsource(inspect.getmodule(_player_key)).encode())
    for lib in ("matplotlib", "pillow", "numpy"):
        h.update(f"\0{lib}={metadata.version(lib)}".encode())
    try:
        for f in dataclasses.fields(result):
            if f.name != "meta":
                h.update(f"\0{f.name}\0".encode())
                _feed(h, getattr(result, f.name))
        _feed(h, options)
    except _Unkeyable:
        return None
    return h.hexdigest()


def to_html(result, fps=12, playback=1.0, dpi=72, default_mode="loop", progress=None,
            colors=64, use_cache=True, **scene_kw) -> AnimationHTML:
    """The animation as a self-contained JavaScript player (what matplotlib's ``to_jshtml`` writes).

    The frames are embedded as palette PNG images of ``colors`` colours, so the
    page plays without a kernel or a network. ``progress(i, n)`` is called after
    each rendered frame. With ``use_cache`` (and no ``progress``) the player is kept
    in the package's cache (:mod:`scooter.toolkit.cache`) under the content of the
    run, the options, this module's source and the drawing libraries' versions:
    drawing the frames takes seconds, reading them back milliseconds.
    """
    if use_cache and progress is None:
        from ..toolkit import cache
        options = dict(fps=fps, playback=playback, dpi=dpi, default_mode=default_mode,
                       colors=colors, **scene_kw)
        key = _player_key(result, options)
        if key is None:
            return to_html(result, use_cache=False, **options)
        hit = cache.load("animation", key)
        found = _PLAYER_ID.search(hit) if isinstance(hit, str) else None
        if found:
            # a player of its own on the page: matplotlib names its elements by a fresh id
            return AnimationHTML(hit.replace(found.group(1), uuid.uuid4().hex))
        html = to_html(result, use_cache=False, **options)
        cache.store("animation", key, str(html))
        return html
    anim = animate(result, fps=fps, playback=playback, **scene_kw)
    n = len(anim.frame_indices)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "animation.html")
        # embed_limit in MB: size the limit to the frames rather than fail silently.
        writer = _PaletteHTMLWriter(fps=fps, embed_frames=True, default_mode=default_mode,
                                    embed_limit=max(20.0, 0.2 * n), colors=colors)
        anim.save(str(path), writer=writer, dpi=dpi,
                  progress_callback=(lambda i, total: progress(i + 1, total)) if progress else None)
        html = path.read_text()
    return AnimationHTML(offline_player(html))


# matplotlib's player takes its button icons from a Font Awesome stylesheet on a CDN;
# the book and the written files must work offline, so the icons become plain symbols.
_FONT_AWESOME = re.compile(r'<link rel="stylesheet"\s*href="https?://[^"]*font-awesome[^"]*">')
_ICONS = {
    "fa-minus": "&minus;",
    "fa-fast-backward": "|&#9664;&#9664;",
    "fa-step-backward": "|&#9664;",
    "fa-play fa-flip-horizontal": "&#9664;",
    "fa-pause": "||",
    "fa-play": "&#9654;",
    "fa-step-forward": "&#9654;|",
    "fa-fast-forward": "&#9654;&#9654;|",
    "fa-plus": "+",
}


def offline_player(html: str) -> str:
    """The player's HTML with no stylesheet from the network: icons replaced by symbols."""
    html = _FONT_AWESOME.sub("", html)
    for icon, symbol in _ICONS.items():
        html = html.replace(f'<i class="fa {icon}"></i>', symbol)
    return html


def save(result, path, fps=12, playback=1.0, dpi=72, progress=None, **scene_kw) -> Path:
    """Write the animation to ``path``: ``.html`` (JavaScript player), ``.gif`` or ``.mp4``.

    MP4 needs ``ffmpeg`` on the ``PATH``. Returns the path.
    """
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise ValueError(f"the output must end in .html, .gif or .mp4, got {str(path)!r}")
    if fmt == "mp4" and shutil.which("ffmpeg") is None:
        raise ValueError("MP4 needs ffmpeg, which is not installed; write .html or .gif instead")
    if fmt == "html":
        write_text(path, to_html(result, fps=fps, playback=playback, dpi=dpi, progress=progress,
                                 **scene_kw))
        return path
    anim = animate(result, fps=fps, playback=playback, **scene_kw)
    if fmt == "gif":
        writer = PillowWriter(fps=fps)
    else:
        from matplotlib.animation import FFMpegWriter
        writer = FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
    with atomic_path(path) as tmp:
        anim.save(str(tmp), writer=writer, dpi=dpi,
                  progress_callback=(lambda i, total: progress(i + 1, total)) if progress
                  else None)
    return path


# -- command line: python -m scooter animate ---------------------------------------------
def add_arguments(parser):
    """Options of ``python -m scooter animate``: the simulate options plus the output."""
    from .simulation_options import add_simulation_arguments
    add_simulation_arguments(parser)
    parser.add_argument("--output", required=True, metavar="FILE",
                        help="FILE.html (JavaScript player), FILE.gif or FILE.mp4 (needs ffmpeg)")
    parser.add_argument("--fps", type=float, default=12.0, help="frames per second (default 12)")
    parser.add_argument("--playback", type=float, default=1.0,
                        help="simulated seconds per second of playback (default 1, real time)")
    parser.add_argument("--dpi", type=float, default=72.0, help="resolution (default 72)")


def run(args) -> int:
    """Simulate, then write the animation; bad input raises :class:`~.cli.UsageError`."""
    from ..toolkit.errors import UsageError, check_outputs
    from .simulation_options import simulation_kwargs
    from ..analysis.simulate import simulate
    check_outputs(output=(args.output, tuple("." + f for f in FORMATS)))
    fmt = Path(args.output).suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise UsageError(f"--output must name a .html, .gif or .mp4 file, got {args.output!r}")
    if fmt == "mp4" and shutil.which("ffmpeg") is None:
        raise UsageError("--output .mp4 needs ffmpeg, which is not installed; use .html or .gif")
    if not (math.isfinite(args.fps) and 0 < args.fps <= 60):
        raise UsageError(f"--fps must be in (0, 60], got {args.fps}")
    if not (math.isfinite(args.playback) and 0 < args.playback <= 10):
        raise UsageError(f"--playback must be in (0, 10], got {args.playback}")
    if not (math.isfinite(args.dpi) and 20 <= args.dpi <= 300):
        raise UsageError(f"--dpi must be in [20, 300], got {args.dpi}")
    kwargs = simulation_kwargs(args)
    from ..models.scenarios import get_scenario
    t_end = get_scenario(args.scenario, t_end=args.t_end).t_end
    frames = int(math.floor(t_end * args.fps / args.playback + 1e-9)) + 1
    if frames > MAX_FRAMES:                   # before the run (issue 22.12)
        raise UsageError(f"--playback {args.playback:g} at --fps {args.fps:g} would make "
                         f"{frames} frames of the {t_end:g} s run; at most {MAX_FRAMES}")
    try:
        result = simulate(**kwargs)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    print(result.summary())
    wall0 = time.perf_counter()
    quiet = getattr(args, "quiet", False)

    def progress(i, n):
        if not quiet and (i == n or i % max(1, n // 10) == 0):
            import sys
            print(f"[animate] frame {i} of {n}", file=sys.stderr, flush=True)

    path = save(result, args.output, fps=args.fps, playback=args.playback, dpi=args.dpi,
                progress=progress)
    size = path.stat().st_size
    n = len(frame_indices(result.t, args.fps, args.playback))
    print(f"wrote {path} ({n} frames at {args.fps:g} fps, {size / 1e6:.2f} MB, "
          f"{time.perf_counter() - wall0:.1f} s to render)")
    return 0
