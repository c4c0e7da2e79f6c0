"""Figures of :mod:`scooter.faces.plotting`: labelled axes with units, the expected lines."""
import dataclasses
import re

import numpy as np
import pytest

from scooter.faces import plotting
from scooter.models.model import COORDINATES
from scooter.models.scenarios import get_scenario

UNIT = re.compile(r"\((m|rad|m/s|rad/s|N|N m|J|s|km/h|m or rad)\)$")


@pytest.fixture(scope="module")
def result():
    from scooter.analysis.simulate import simulate
    return simulate("constant-speed", t_end=0.3, progress=False)


@pytest.fixture(scope="module")
def motor(result):
    """The same run relabelled as motor, with a shifted x2: enough to test an overlay."""
    q = result.q.copy()
    q[:, 0] *= 1.5
    return dataclasses.replace(result, scenario=get_scenario("motor", t_end=0.3), q=q)


def visible_axes(fig):
    return [ax for ax in fig.axes if ax.get_visible() and ax.name == "rectilinear"
            and ax.get_ylabel() != "(km/h)" and ax.get_label() != "<colorbar>"]


def assert_labelled(fig):
    axes = visible_axes(fig)
    assert axes
    for ax in axes:
        assert UNIT.search(ax.get_ylabel()), ax.get_ylabel()
        xlabel = ax.get_xlabel()
        assert xlabel in ("", plotting.TIME_LABEL)
    assert any(ax.get_xlabel() == plotting.TIME_LABEL for ax in axes)


def test_labels_carry_units():
    assert plotting.quantity_label("x2") == "x2 (m)"
    assert plotting.quantity_label("theta62") == "theta62 (rad)"
    assert plotting.quantity_label("s43_d") == "s43dot (m/s)"
    assert plotting.quantity_label("lam_phi82").endswith("(N m)")
    assert plotting.quantity_label("lam_vPF_x").endswith("(N)")
    for name in COORDINATES:
        assert UNIT.search(plotting.quantity_label(name))
        assert UNIT.search(plotting.quantity_label(name + "_d"))
    with pytest.raises(KeyError, match="unknown quantity"):
        plotting.quantity_label("x9")


def test_quantities_follow_the_sign_convention(result):
    np.testing.assert_array_equal(plotting.quantity(result, "N_front"), -result.lam[:, 0])
    np.testing.assert_array_equal(plotting.quantity(result, "N_rear"), -result.lam[:, 1])
    np.testing.assert_array_equal(plotting.quantity(result, "lam_vPR_y"), -result.lam[:, 11])
    # the ground pushes up: positive normal forces once settled, adding up to about the weight
    N = result.normal_forces[-1]
    assert (N > 0).all()
    assert N.sum() == pytest.approx(result.params.total_mass * result.params.grav, rel=0.2)


def test_time_history_single_and_several(result):
    ax = plotting.plot_time_history(result, "z2")
    assert ax.get_ylabel() == "z2 (m)" and ax.get_xlabel() == "time t (s)"
    np.testing.assert_array_equal(ax.lines[0].get_ydata(), result["z2"])
    ax = plotting.plot_time_history(result, ["theta2", "theta62"])
    assert ax.get_ylabel() == "theta2, theta62 (rad)"
    assert [line.get_label() for line in ax.lines] == ["theta2", "theta62"]
    with pytest.raises(ValueError, match="different units"):
        plotting.plot_time_history(result, ["x2", "theta2"])


def test_summary_figure(result):
    fig = plotting.summary_figure(result)
    assert_labelled(fig)
    labels = [ax.get_ylabel() for ax in visible_axes(fig)]
    for expected in ("x2 (m)", "x2dot (m/s)", "z2 (m)", "theta62 (rad)", "s43 (m)",
                     "normal force N (N)", "holonomic residual |C| (m or rad)"):
        assert expected in labels
    # km/h only at the edge: a labelled secondary axis of the speed panel
    speed = visible_axes(fig)[labels.index("x2dot (m/s)")]
    assert [sec.get_ylabel() for sec in speed.child_axes] == ["(km/h)"]
    forces = visible_axes(fig)[labels.index("normal force N (N)")]
    np.testing.assert_array_equal(forces.lines[0].get_ydata(), -result.lam[:, 0])
    residuals = visible_axes(fig)[labels.index("holonomic residual |C| (m or rad)")]
    assert len(residuals.lines) == 8 and residuals.get_yscale() == "log"


def test_rider_scenarios_show_the_rider_angle(result):
    pitch = dataclasses.replace(result, scenario=get_scenario("rider-pitch"))
    labels = [ax.get_ylabel() for ax in visible_axes(plotting.summary_figure(pitch))]
    assert "theta82, theta2 (rad)" in labels
    roll = dataclasses.replace(result, scenario=get_scenario("rider-roll"), fell_at=0.2)
    fig = plotting.summary_figure(roll)
    assert "phi2, phi82, delta (rad)" in [ax.get_ylabel() for ax in visible_axes(fig)]
    assert "fell at t = 0.20 s" in fig.get_suptitle()


def test_controlled_run_shows_what_it_steers_and_the_torque():
    from scooter.analysis.simulate import simulate
    from scooter.models.model import INPUTS
    run = simulate("constant-speed", t_end=0.3, controller="lqr", roll_rate=0.2,
                   torque_limit=4.0, progress=False)
    fig = plotting.summary_figure(run)
    assert_labelled(fig)
    axes = visible_axes(fig)
    labels = [ax.get_ylabel() for ax in axes]
    assert len(axes) == 10 and "phi2, delta (rad)" in labels
    torque = axes[labels.index("steer torque T_delta (N m)")]
    T = torque.lines[0].get_ydata()
    np.testing.assert_array_equal(T, run.u[:, INPUTS.index("T_delta")])
    assert np.abs(T).max() == pytest.approx(4.0)          # the kick saturates the limit
    assert sorted(line.get_ydata()[0] for line in torque.lines[1:]) == [-4.0, 4.0]
    assert torque.get_xlabel() == plotting.TIME_LABEL
    lane = dataclasses.replace(run, scenario=get_scenario("lane-change"),
                               u=run.u * 0.1)            # 0.4 N m: far from the 4 N m limit
    axes = visible_axes(plotting.summary_figure(lane))
    assert "y2 (m)" in [ax.get_ylabel() for ax in axes]
    assert len(axes[-1].lines) == 1 and "limit +-4 N m" in axes[-1].lines[0].get_label()
    assert len(visible_axes(plotting.summary_figure(dataclasses.replace(run, meta={})))) == 8


def test_coordinates_speeds_multipliers_residuals(result):
    fig = plotting.plot_coordinates(result)
    assert_labelled(fig)
    assert len(visible_axes(fig)) == 17
    fig = plotting.plot_speeds(result, ["x2", "theta54"])
    assert [ax.get_ylabel() for ax in visible_axes(fig)] == ["x2dot (m/s)", "theta54dot (rad/s)"]
    fig = plotting.plot_multipliers(result)
    assert_labelled(fig)
    axes = visible_axes(fig)
    assert [ax.get_ylabel() for ax in axes] == ["normal force N (N)", "reaction -lambda (N)",
                                                "reaction -lambda (N m)", "reaction -lambda (N)"]
    assert sum(len(ax.lines) for ax in axes[1:]) == 10      # the other 10 multipliers
    fig = plotting.plot_residuals(result)
    assert_labelled(fig)
    assert [len(ax.lines) for ax in visible_axes(fig)] == [8, 4]


def test_overlay_and_thesis_figures(result, motor):
    runs = {"constant speed": result, "motor": motor}
    names = ["x2", "x2_d", "z2", "theta62", "s43"]
    fig = plotting.overlay_figure(runs, names)
    assert_labelled(fig)
    axes = visible_axes(fig)
    assert [ax.get_ylabel() for ax in axes] == [plotting.quantity_label(n) for n in names]
    for ax in axes:
        assert [line.get_label() for line in ax.lines] == ["constant speed", "motor"]
    np.testing.assert_array_equal(axes[0].lines[1].get_ydata(), motor["x2"])
    figures = plotting.thesis_figures("motor", runs)
    assert list(figures) == [f"Figure {num}: {n}" for num, n in plotting.THESIS_FIGURES["motor"]]
    for key, f in figures.items():
        assert_labelled(f)
        assert len(visible_axes(f)[0].lines) == 2, key
    figures = plotting.thesis_figures("constant-speed", {"constant speed": result})
    assert "Figure 4-1: residual_holonomic" in figures
    assert len(visible_axes(figures["Figure 4-2: residual_nonholonomic"])[0].lines) == 4
    fig = plotting.thesis_overview("rider-pitch", {"A = 0.2": result, "A = 0.3": result})
    assert "normal force N_F = -lambda1" in " ".join(ax.get_ylabel() for ax in fig.axes)
    with pytest.raises(ValueError, match="unknown scenario"):
        plotting.thesis_figures("flying", runs)


def test_thesis_runs_asks_for_the_overlays():
    calls = []

    def spy(name, **kwargs):
        calls.append((name, kwargs))
        return name

    assert list(plotting.thesis_runs("brake", simulate=spy, t_end=1.0)) == ["constant speed", "brake"]
    assert calls == [("constant-speed", {"t_end": 1.0}), ("brake", {"t_end": 1.0})]
    calls.clear()
    runs = plotting.thesis_runs("rider-roll", simulate=spy)
    assert list(runs) == ["A = 0.05 rad, w = 0.5 rad/s", "A = 0.5 rad, w = 1 rad/s"]
    assert calls[1] == ("rider-roll", {"amplitude": 0.5, "omega": 1.0})


def test_cli_plot_writes_the_summary_figure(tmp_path, monkeypatch, result):
    import scooter.analysis.simulate
    from scooter.faces.cli import main
    monkeypatch.setattr(scooter.analysis.simulate, "simulate", lambda **kw: result)
    out = tmp_path / "summary.png"
    assert main(["simulate", "constant-speed", "--t-end", "0.3", "--quiet", "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
