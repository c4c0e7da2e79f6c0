"""The widget explorer: built without a browser, Run driven from the test with a spy."""
import math
import sys

import pytest

from scooter.models.parameters import Parameters
from scooter.faces.widgets import PARAMETER_SLIDERS, SETTING_SLIDERS, Explorer, explorer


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
    for name in ["scenario", *SETTING_SLIDERS, "alpha", "beta", *PARAMETER_SLIDERS, "backend",
                 "animate"]:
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
                      amplitude=0.0, omega=0.0, t_end=0.2, alpha=40.0, beta=60.0, progress=True)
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
