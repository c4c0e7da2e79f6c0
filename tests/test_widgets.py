"""The widget explorer: built without a browser, Run driven from the test with a spy."""
import math
import sys

import pytest

from scooter.models.parameters import Parameters
from scooter.faces.widgets import (CONTROL_SLIDERS, PARAMETER_SLIDERS, SETTING_SLIDERS, Explorer,
                                   explorer)


@pytest.fixture(scope="module")
def result():
    from scooter.analysis.simulate import simulate
    return simulate("brake", t_end=0.2, progress=False)


class Spy:
    """Records the keyword arguments, prints a progress line like simulate, returns ``result``."""

    def __init__(self, result=None, error=None):
        self.calls = []
        self.result = result
        self.error = error

    def __call__(self, **kwargs):
        self.calls.append(kwargs)
        print("[simulate brake] t =   0.10 s of 0.2 s ( 50 %), 0.1 s wall", file=sys.stderr)
        if self.error is not None:
            raise self.error
        return self.result


def test_explorer_builds_with_every_control():
    ex = explorer(simulate=Spy(), backends=["lambdify", "numba"])
    for name in ["scenario", *SETTING_SLIDERS, "controller", *CONTROL_SLIDERS, "alpha", "beta",
                 *PARAMETER_SLIDERS, "backend", "animate"]:
        assert name in ex.controls
    assert ex.controls["backend"].options == ("lambdify", "numba")
    assert ex.parameters() == Parameters()              # thesis values to start with
    assert ex.controls["lambda"].value == pytest.approx(18.0)      # degrees at the edge
    assert ex.controls["lambda"].description.endswith("(deg)")
    assert "application/vnd.jupyter.widget-view+json" in ex._repr_mimebundle_()
    ex.controls["scenario"].value = "rider-pitch"       # the scenario's own settings load
    assert (ex.controls["amplitude"].value, ex.controls["omega"].value) == (0.2, 2.0)
    assert ex.controls["torque_slope"].disabled and not ex.controls["amplitude"].disabled


def test_run_calls_simulate_with_exactly_the_widget_values(result):
    spy = Spy(result)
    ex = Explorer(simulate=spy)
    c = ex.controls
    c["scenario"].value = "brake"
    c["speed"].value = 6.5
    c["torque_slope"].value = 1.5
    c["t_end"].value = 0.2
    c["alpha"].value = 40.0
    c["beta"].value = 60.0
    c["m8"].value = 80.0
    c["lambda"].value = 20.0
    c["k4"].value = 100e3
    c["d6"].value = 5.0
    c["RR"].value = 0.1
    c["animate"].value = True
    c["backend"].value = "lambdify"
    ex.fps = 5
    assert ex.run() is result
    assert len(spy.calls) == 1
    kw = spy.calls[0]
    assert kw.pop("params") == Parameters(m8=80.0, k4=100e3, d6=5.0, RR=0.1,
                                          **{"lambda": 20.0 * math.pi / 180})
    assert kw == dict(scenario="brake", backend="lambdify", speed=6.5, torque_slope=1.5,
                      amplitude=0.0, omega=0.0, t_end=0.2, controller="none", gain=None,
                      torque_limit=None, offset=None, radius=None, roll_rate=0.0, alpha=40.0,
                      beta=60.0, progress=True)
    assert ex.message.value == ""
    assert ex.progress.value == 100.0
    assert "s wall" in ex.status.value and ex.wall_time is not None
    kinds = [next(iter(o.get("data", {"stream": 0}))) for o in ex.output.outputs]
    assert kinds == ["stream", "stream", "image/png", "text/html"]      # text, figure, animation
    assert "new Animation(" in ex.output.outputs[-1]["data"]["text/html"]
    assert "wall" in ex.output.outputs[0]["text"]


def test_progress_lines_move_the_bar():
    seen = []
    ex = Explorer(simulate=Spy(object()))
    ex.progress.observe(lambda ch: seen.append(ch["new"]), names="value")
    ex.run()
    assert 50.0 in seen and ex.progress.value == 100.0


def test_reset_to_thesis_values():
    ex = Explorer(simulate=Spy())
    ex.controls["scenario"].value = "motor"
    ex.controls["k6"].value = 100.0
    ex.controls["torque_slope"].value = 7.0
    ex.controls["beta"].value = 10.0
    ex.reset()
    assert ex.parameters() == Parameters()
    assert ex.controls["torque_slope"].value == 2.0 and ex.controls["beta"].value == 50.0


def test_bad_value_shows_a_message_not_a_traceback():
    spy = Spy()
    ex = Explorer(simulate=spy)
    ex.controls["RF"].value = 0.0
    assert ex.run() is None
    assert spy.calls == []                      # rejected before simulating
    assert "parameter RF must be &gt; 0" in ex.message.value
    assert "Error: parameter RF must be > 0" in ex.output.outputs[0]["text"]
    assert "Traceback" not in ex.message.value
    ex.controls["RF"].value = 0.105
    ex.controls["t_end"].value = 0.0
    assert ex.run() is None
    assert "t_end must be in (0, 1000] s" in ex.message.value


def test_failure_inside_simulate_is_shown():
    ex = Explorer(simulate=Spy(error=ValueError("alpha must be a finite number >= 0")))
    assert ex.run() is None
    assert "alpha must be a finite number" in ex.message.value
    assert ex.progress.bar_style == "danger" and not ex.run_button.disabled
    ex = Explorer(simulate=Spy(error=RuntimeError("solver exploded")))
    assert ex.run() is None
    assert "RuntimeError: solver exploded" in ex.message.value


def test_controller_defaults_are_the_packages():
    from scooter.analysis.control import CONTROLLERS, DEFAULT_ROLL_RATE_GAIN, DEFAULT_TORQUE_LIMIT
    from scooter.models.scenarios import SCENARIOS
    from scooter.faces.widgets import CONTROLLER_CHOICES
    assert CONTROLLER_CHOICES == CONTROLLERS
    assert CONTROL_SLIDERS["gain"][5] == DEFAULT_ROLL_RATE_GAIN["scooter"]
    assert CONTROL_SLIDERS["torque_limit"][5] == DEFAULT_TORQUE_LIMIT
    assert CONTROL_SLIDERS["offset"][5] == SCENARIOS["lane-change"].offset
    assert CONTROL_SLIDERS["radius"][5] == SCENARIOS["turn"].radius


def test_controller_menu_follows_the_scenario():
    spy = Spy()
    ex = Explorer(simulate=spy)
    c = ex.controls
    assert c["controller"].value == "none"
    assert c["gain"].disabled and c["torque_limit"].disabled
    assert c["offset"].disabled and c["radius"].disabled and not c["roll_rate"].disabled
    c["scenario"].value = "lane-change"          # its outer loop is designed with LQR only
    assert c["controller"].options == ("lqr",) and c["controller"].value == "lqr"
    assert not c["offset"].disabled and c["radius"].disabled and not c["torque_limit"].disabled
    c["offset"].value = -2.0
    c["torque_limit"].value = 20.0
    ex.run()
    kw = spy.calls[-1]
    assert (kw["scenario"], kw["controller"], kw["offset"], kw["radius"], kw["gain"],
            kw["torque_limit"]) == ("lane-change", "lqr", -2.0, None, None, 20.0)
    c["scenario"].value = "turn"
    assert c["offset"].disabled and not c["radius"].disabled and c["radius"].value == 10.0
    c["scenario"].value = "rider-roll"
    assert c["controller"].options == ("none", "lqr", "roll-rate") and c["controller"].value == "none"
    c["controller"].value = "roll-rate"
    assert not c["gain"].disabled
    c["gain"].value = 80.0
    c["roll_rate"].value = -0.3
    ex.run()
    kw = spy.calls[-1]
    assert (kw["controller"], kw["gain"], kw["torque_limit"], kw["roll_rate"]) == \
        ("roll-rate", 80.0, 20.0, -0.3)
    c["gain"].value = 0.0
    ex.reset()
    assert c["gain"].value == 50.0 and c["torque_limit"].value == 10.0 and c["roll_rate"].value == 0.0


def test_bad_controller_setting_is_a_message():
    spy = Spy()
    ex = Explorer(simulate=spy)
    ex.controls["roll_rate"].max = 10.0             # a slider range widened past the scenario's
    ex.controls["roll_rate"].value = 8.0
    assert ex.run() is None and spy.calls == []
    assert "roll_rate" in ex.message.value and "[-5, 5] rad/s" in ex.message.value


def test_lqr_from_the_explorer_catches_a_roll_rate_kick():
    """A real run through the panel: the LQR rider takes out a 0.2 rad/s roll-rate kick at
    5 m/s (to below 1e-3 rad/s in 2 s), where the uncontrolled run is stopped by the front
    wheel lifting off within 0.2 s."""
    from scooter.models.model import COORDINATES
    ex = Explorer(backends=["numba"])
    c = ex.controls
    c["t_end"].value = 2.0
    c["roll_rate"].value = 0.2
    c["animate"].value = False
    c["controller"].value = "lqr"
    run = ex.run()
    assert ex.message.value == "", ex.message.value
    i = COORDINATES.index("phi2")
    assert run.fell_at is None and run.t[-1] == pytest.approx(2.0)
    assert run.qd[0, i] == pytest.approx(0.2)
    assert abs(run.qd[-1, i]) < 1e-3
    assert run.meta["controller"]["controller"] == "lqr"
    c["controller"].value = "none"
    free = ex.run()
    assert free.fell_at is not None and free.fell_at < 0.2
    assert "fell at" in ex.status.value
