"""An ipywidgets explorer of the scooter's simulations (book chapter 8).

``explorer()`` builds a panel of controls: the scenario, its settings (speed,
torque slope, rider amplitude and frequency, duration), the rider's steer-torque
controller of chapter 11 (none, LQR or roll-rate feedback, its gain and torque
limit, the lane change's offset, the turn's radius and an initial roll-rate
kick), the Baumgarte coefficients, the main physical parameters and the backend. Nothing runs while
sliders move; **Run** validates the values, simulates with a progress bar and
shows the summary figure, the 3-D animation and the wall time. A bad value is
reported as a one-line message in the panel, not as a traceback. **Reset to
thesis values** puts every control back to the thesis.

Degrees appear only here, at the edge: the steer-axis tilt slider is in degrees
and is converted to radians for :class:`~scooter.models.parameters.Parameters`.

The class is testable without a browser: the controls are in
``Explorer.controls``, ``Explorer.run()`` is the Run button's callback, and the
simulation function is injected (``Explorer(simulate=spy)``).

>>> ex = Explorer(simulate=lambda **kw: None, backends=["lambdify"])
>>> ex.controls["speed"].value = 6.0
>>> ex.controls["lambda"].value = 20.0               # degrees on the slider
>>> kw = ex.simulation_kwargs()
>>> kw["speed"], round(kw["params"]["lambda"], 4)     # radians inside
(6.0, 0.3491)
"""
from __future__ import annotations

import base64
import contextlib
import html
import io
import math
import re
import sys
import threading
import time

import ipywidgets as W

from ..analysis.control import CONTROLLERS, DEFAULT_ROLL_RATE_GAIN, DEFAULT_TORQUE_LIMIT
from ..models.parameters import PARAMETER_INFO, Parameters
from ..models.scenarios import NEEDS_CONTROLLER, SCENARIOS, get_scenario, scenario_names

__all__ = ["Explorer", "explorer", "PARAMETER_SLIDERS", "SETTING_SLIDERS", "CONTROL_SLIDERS",
           "CONTROLLER_CHOICES"]

# Scenario settings: name -> (description, min, max, step, unit).
SETTING_SLIDERS = {
    "speed": ("speed v", 0.0, 15.0, 0.1, "m/s"),
    "torque_slope": ("torque slope K", 0.0, 10.0, 0.1, "N m/s"),
    "amplitude": ("rider amplitude A", 0.0, 0.6, 0.01, "rad"),
    "omega": ("rider frequency w", 0.0, 10.0, 0.1, "rad/s"),
    "t_end": ("duration", 0.0, 10.0, 0.1, "s"),
}
# The rider's controller (book chapter 11): the choices, and its settings as
# name -> (description, min, max, step, unit, default). The defaults are the package's own:
# those of scooter.analysis.control and of the lane-change and turn scenarios.
CONTROLLER_CHOICES = CONTROLLERS
CONTROL_SLIDERS = {
    "gain": ("roll-rate gain k", 0.0, 500.0, 1.0, "N m s/rad", DEFAULT_ROLL_RATE_GAIN["scooter"]),
    "torque_limit": ("steer-torque limit", 0.5, 50.0, 0.5, "N m", DEFAULT_TORQUE_LIMIT),
    "offset": ("lane-change offset", -5.0, 5.0, 0.1, "m", SCENARIOS["lane-change"].offset),
    "radius": ("turn radius", 3.0, 100.0, 0.5, "m", SCENARIOS["turn"].radius),
    "roll_rate": ("initial roll rate", -1.0, 1.0, 0.01, "rad/s", 0.0),
}
# Physical parameters: name -> (description, min, max, step, unit, to SI factor).
PARAMETER_SLIDERS = {
    "m8": ("rider mass m8", 30.0, 150.0, 0.1, "kg", 1.0),
    "lambda": ("steer-axis tilt", 0.0, 40.0, 0.5, "deg", math.pi / 180),
    "k4": ("front stiffness k4", 0.0, 400e3, 1e3, "N/m", 1.0),
    "d4": ("front damping d4", 0.0, 2000.0, 1.0, "N s/m", 1.0),
    "k6": ("rear stiffness k6", 0.0, 3000.0, 1.0, "N m/rad", 1.0),
    "d6": ("rear damping d6", 0.0, 50.0, 0.01, "N m s/rad", 1.0),
    "RF": ("front wheel radius RF", 0.0, 0.2, 0.001, "m", 1.0),
    "RR": ("rear wheel radius RR", 0.0, 0.2, 0.001, "m", 1.0),
}
_STYLE = {"description_width": "190px"}     # the longest label, "rear damping d6 (N m s/rad)"
_LAYOUT = W.Layout(width="100%")            # of its column: half the panel
_PERCENT = re.compile(r"\(\s*(\d+(?:\.\d+)?)\s*%\)")


class _ThreadStderr(io.TextIOBase):
    """``sys.stderr`` while explorers run: each thread's writes go to its own stream.

    ``contextlib.redirect_stderr`` swaps one process-wide object, so explorers
    running in several threads would read each other's progress (and leave
    ``sys.stderr`` swapped). This router is installed once; a thread that has
    registered a stream writes there, every other thread to the original.
    """

    _lock = threading.Lock()

    def __init__(self, original):
        self.original = original
        self.streams = {}

    def writable(self):
        return True

    def write(self, text):
        return self.streams.get(threading.get_ident(), self.original).write(text)

    def flush(self):
        self.streams.get(threading.get_ident(), self.original).flush()

    @classmethod
    @contextlib.contextmanager
    def redirect(cls, stream):
        """Send this thread's ``sys.stderr`` writes to ``stream`` inside the block."""
        with cls._lock:
            router = sys.stderr if isinstance(sys.stderr, cls) else cls(sys.stderr)
            sys.stderr = router
            router.streams[threading.get_ident()] = stream
        try:
            yield stream
        finally:
            with cls._lock:
                router.streams.pop(threading.get_ident(), None)
                if not router.streams and sys.stderr is router:
                    sys.stderr = router.original


class _ProgressStream(io.TextIOBase):
    """A text stream that turns ``simulate``'s progress lines into callbacks."""

    def __init__(self, callback):
        self.callback = callback
        self._buffer = ""

    def writable(self):
        return True

    def write(self, text):
        self._buffer += text
        *lines, self._buffer = self._buffer.split("\n")
        for line in lines:
            if line.strip():
                match = _PERCENT.search(line)
                self.callback(line.strip(), float(match.group(1)) if match else None)
        return len(text)


def _thesis_parameter_value(name):
    """A parameter's thesis value in its slider's unit."""
    return Parameters()[name] / PARAMETER_SLIDERS[name][5]


class Explorer:
    """The widget explorer; ``Explorer(simulate=...)``, display ``explorer.widget``.

    Parameters
    ----------
    simulate : callable, optional
        Called as ``simulate(scenario=..., backend=..., params=..., t_end=...,
        speed=..., torque_slope=..., amplitude=..., omega=..., controller=...,
        gain=..., torque_limit=..., offset=..., radius=..., roll_rate=...,
        alpha=..., beta=..., progress=True)`` (a setting that does not apply to the
        chosen scenario or controller is ``None``); default
        :func:`scooter.analysis.simulate.simulate`.
    backends : sequence of str, optional
        Choices of the backend toggle; default the registered backends.
    fps : float
        Frame rate of the animation shown after a run.

    Attributes
    ----------
    controls : dict
        Every input widget by name: ``scenario``, the settings of
        :data:`SETTING_SLIDERS`, ``controller`` and the settings of
        :data:`CONTROL_SLIDERS`, ``alpha``, ``beta``, the parameters of
        :data:`PARAMETER_SLIDERS`, ``backend``, ``animate``.
    run_button, reset_button, progress, status, message, output, widget
        The buttons, the progress bar, the status line, the message area (errors
        show here), the output (summary, figure, animation) and the whole panel.
    last_result, last_kwargs, wall_time
        Of the latest run.
    """

    def __init__(self, simulate=None, backends=None, fps=10.0):
        if simulate is None:
            from ..analysis.simulate import simulate
        self.simulate = simulate
        if backends is None:
            from ..backends import DEFAULT_BACKEND, available_backends
            backends = available_backends()
            default_backend = DEFAULT_BACKEND
        else:
            backends = list(backends)
            default_backend = backends[0]
        self.fps = fps
        self.last_result = None
        self.last_kwargs = None
        self.wall_time = None
        c = self.controls = {}
        c["scenario"] = W.Dropdown(options=scenario_names(), value="constant-speed",
                                   description="scenario", style=_STYLE, layout=_LAYOUT)
        for name, (text, lo, hi, step, unit) in SETTING_SLIDERS.items():
            c[name] = W.FloatSlider(value=0.0, min=lo, max=hi, step=step,
                                    description=f"{text} ({unit})", style=_STYLE, layout=_LAYOUT,
                                    continuous_update=False, readout_format=".3g")
        c["controller"] = W.Dropdown(options=CONTROLLER_CHOICES, value="none",
                                     description="rider's controller", style=_STYLE,
                                     layout=_LAYOUT)
        for name, (text, lo, hi, step, unit, default) in CONTROL_SLIDERS.items():
            c[name] = W.FloatSlider(value=default, min=lo, max=hi, step=step,
                                    description=f"{text} ({unit})", style=_STYLE, layout=_LAYOUT,
                                    continuous_update=False, readout_format=".3g")
        for name in ("alpha", "beta"):
            c[name] = W.FloatSlider(value=50.0, min=0.0, max=200.0, step=1.0,
                                    description=f"Baumgarte {name} (1/s)", style=_STYLE,
                                    layout=_LAYOUT, continuous_update=False)
        for name, (text, lo, hi, step, unit, _f) in PARAMETER_SLIDERS.items():
            c[name] = W.FloatSlider(value=_thesis_parameter_value(name), min=lo, max=hi, step=step,
                                    description=f"{text} ({unit})", style=_STYLE, layout=_LAYOUT,
                                    continuous_update=False, readout_format=".4g",
                                    tooltip=PARAMETER_INFO[name][1])
        c["backend"] = W.ToggleButtons(options=backends, value=default_backend,
                                       description="backend", style=_STYLE)
        c["animate"] = W.Checkbox(value=True, description="show the 3-D animation",
                                  style={"description_width": "initial"}, indent=False)
        self.run_button = W.Button(description="Run", button_style="primary", icon="play")
        self.reset_button = W.Button(description="Reset to thesis values", icon="undo",
                                     layout=W.Layout(width="auto"))
        self.progress = W.FloatProgress(value=0.0, min=0.0, max=100.0, description="progress",
                                        style=_STYLE, layout=W.Layout(width="50%"))
        self.status = W.Label(value="set the values, then press Run")
        self.message = W.HTML(value="")
        self.output = W.Output()
        self.run_button.on_click(lambda _b: self.run())
        self.reset_button.on_click(lambda _b: self.reset())
        c["scenario"].observe(self._on_scenario, names="value")
        c["controller"].observe(lambda _change: self._grey_out(), names="value")
        self._load_scenario("constant-speed")

        def box(title, names):
            return W.VBox([W.HTML(f"<b>{title}</b>")] + [c[n] for n in names],
                          layout=W.Layout(width="50%", padding="0 12px 0 0"))

        self.widget = W.VBox([
            W.HBox([box("Scenario", ["scenario", *SETTING_SLIDERS]),
                    box("Physical parameters", list(PARAMETER_SLIDERS))]),
            W.HBox([box("Rider's controller (chapter 11)", ["controller", *CONTROL_SLIDERS]),
                    box("Integration", ["alpha", "beta", "backend", "animate"])]),
            W.HBox([self.run_button, self.reset_button]),
            W.HBox([self.progress, self.status]),
            self.message,
            self.output,
        ])

    # -- display ---------------------------------------------------------------------
    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)

    # -- controls ----------------------------------------------------------------------
    def _on_scenario(self, change):
        self._load_scenario(change["new"])

    def _load_scenario(self, name):
        """Put the scenario's own settings in the sliders, and its controller in the
        controller's menu (only ``lqr`` for the lane change and the turn, whose outer loop
        is designed with it); grey out what it ignores."""
        sc = SCENARIOS[name]
        c = self.controls
        for key in SETTING_SLIDERS:
            c[key].value = float(getattr(sc, key))
        for key in ("offset", "radius"):      # kept from the last scenario that had one
            if getattr(sc, key):
                c[key].value = float(getattr(sc, key))
        c["roll_rate"].value = float(sc.roll_rate)
        c["torque_slope"].disabled = not sc.torque_sign
        c["amplitude"].disabled = not sc.rider_axis
        c["omega"].disabled = not sc.rider_axis
        if name in NEEDS_CONTROLLER:
            c["controller"].options = ("lqr",)
            c["controller"].value = "lqr"
        else:
            c["controller"].options = CONTROLLER_CHOICES
            c["controller"].value = "none"
        self._grey_out()

    def _grey_out(self):
        """Enable only the controller settings that apply to this scenario and controller."""
        c = self.controls
        scenario, controller = c["scenario"].value, c["controller"].value
        c["gain"].disabled = controller != "roll-rate"
        c["torque_limit"].disabled = controller == "none"
        c["offset"].disabled = scenario != "lane-change"
        c["radius"].disabled = scenario != "turn"

    def reset(self):
        """Every control back to the thesis: scenario settings, alpha = beta = 50, parameters,
        and the controller's settings back to their defaults."""
        for name, spec in CONTROL_SLIDERS.items():
            self.controls[name].value = spec[5]
        self._load_scenario(self.controls["scenario"].value)
        self.controls["alpha"].value = 50.0
        self.controls["beta"].value = 50.0
        for name in PARAMETER_SLIDERS:
            self.controls[name].value = _thesis_parameter_value(name)
        self.message.value = ""
        self.status.value = "reset to the thesis values"

    def parameters(self) -> Parameters:
        """The physical parameters of the sliders (SI); unchanged sliders keep the thesis value."""
        changes = {}
        for name, spec in PARAMETER_SLIDERS.items():
            value = float(self.controls[name].value)
            if value != _thesis_parameter_value(name):
                changes[name] = value * spec[5]
        return Parameters(**changes)

    def simulation_kwargs(self) -> dict:
        """The keyword arguments Run passes to ``simulate``; raises ``ValueError`` for bad input."""
        c = self.controls
        settings = {k: float(c[k].value) for k in SETTING_SLIDERS}
        control = {k: (None if c[k].disabled else float(c[k].value)) for k in CONTROL_SLIDERS}
        scenario_settings = {k: control[k] for k in ("offset", "radius", "roll_rate")}
        get_scenario(c["scenario"].value, **settings, **scenario_settings)   # validates them
        return dict(scenario=c["scenario"].value, backend=c["backend"].value,
                    params=self.parameters(), **settings, controller=c["controller"].value,
                    **control, alpha=float(c["alpha"].value), beta=float(c["beta"].value),
                    progress=True)

    # -- running -----------------------------------------------------------------------
    def _show_error(self, text):
        self.message.value = (f'<div style="color:#b00020"><b>Error:</b> {html.escape(text)}</div>')
        self.output.outputs = ({"output_type": "stream", "name": "stderr",
                                "text": f"Error: {text}\n"},)
        self.status.value = "not run: fix the value and press Run again"

    def _on_progress(self, line, percent):
        if percent is not None:
            self.progress.value = min(100.0, percent)
        self.status.value = line[:120]

    def run(self):
        """The Run button: validate, simulate, show summary, figure, animation and wall time.

        Returns the result, or None when a value was rejected or the run failed
        (the message then says why).
        """
        self.message.value = ""
        self.output.outputs = ()
        self.progress.value = 0.0
        self.progress.bar_style = ""
        try:
            kwargs = self.simulation_kwargs()
        except ValueError as exc:
            self._show_error(str(exc))
            return None
        self.last_kwargs = kwargs
        self.run_button.disabled = True
        self.status.value = f"running {kwargs['scenario']} for {kwargs['t_end']:g} s ..."
        wall0 = time.perf_counter()
        try:
            with _ThreadStderr.redirect(_ProgressStream(self._on_progress)):
                result = self.simulate(**kwargs)
        except Exception as exc:  # noqa: BLE001 - shown to the reader, not raised
            self.progress.bar_style = "danger"
            self._show_error(f"{type(exc).__name__}: {exc}" if not isinstance(exc, ValueError)
                             else str(exc))
            return None
        finally:
            self.run_button.disabled = False
        self.wall_time = time.perf_counter() - wall0
        self.last_result = result
        self.progress.value = 100.0
        self.progress.bar_style = "success"
        t = getattr(result, "t", None)
        done = float(t[-1]) if t is not None and len(t) else kwargs["t_end"]
        text = f"simulated {done:.3g} s of {kwargs['t_end']:g} s in {self.wall_time:.2f} s wall"
        if getattr(result, "fell_at", None) is not None:
            text += f" (fell at t = {result.fell_at:.2f} s)"
        self.status.value = text
        self._show_result(result, text)
        return result

    def _show_result(self, result, text):
        outputs = [{"output_type": "stream", "name": "stdout", "text": text + "\n"}]
        summary = getattr(result, "summary", None)
        if callable(summary):
            outputs.append({"output_type": "stream", "name": "stdout", "text": summary() + "\n"})
        self.output.outputs = tuple(outputs)
        if not hasattr(result, "t"):
            return
        from .plotting import summary_figure
        fig = summary_figure(result)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=72)
        outputs.append({"output_type": "display_data", "metadata": {},
                        "data": {"image/png": base64.b64encode(buf.getvalue()).decode("ascii"),
                                 "text/plain": "<summary figure>"}})
        self.output.outputs = tuple(outputs)
        if self.controls["animate"].value:
            from .animation import to_html
            self.status.value = text + "; rendering the animation ..."
            t0 = time.perf_counter()
            self.progress.value = 0.0

            def progress(i, n):
                self.progress.value = 100.0 * i / n

            page = to_html(result, fps=self.fps, progress=progress)
            anim_s = time.perf_counter() - t0
            outputs.append({"output_type": "display_data", "metadata": {},
                            "data": {"text/html": str(page), "text/plain": "<animation>"}})
            self.output.outputs = tuple(outputs)
            self.status.value = text + f"; animation rendered in {anim_s:.1f} s"


def explorer(simulate=None, **kwargs) -> Explorer:
    """Build the explorer (display the returned object in a notebook)."""
    return Explorer(simulate=simulate, **kwargs)
