"""Linear stability of the scooter and the machinery behind it (book chapter 9)."""
import json

import numpy as np
import pytest

from scooter.faces import cli
from scooter.models.model import COORDINATES
from scooter.models.parameters import Parameters
from scooter.analysis.stability import (ReducedEquations, eigenvalues_vs_speed, linearise,
                                        matrix_pencil, name_lateral, parse_speeds, perturbation_run,
                                        settling_fit, track)
from scooter.analysis.stability.linearisation import _coordinate_derivative, _equations


@pytest.fixture(scope="module")
def lin5():
    return linearise("scooter", 5.0, progress=False)


@pytest.fixture(scope="module")
def sweep():
    return eigenvalues_vs_speed("scooter", [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 7.0, 9.0, 12.0, 15.0],
                                progress=False)


def test_reduced_state_and_modes(lin5):
    assert lin5.state_names == ("phi2", "theta62", "delta", "s43",
                                "phi2_d", "theta62_d", "delta_d", "s43_d")
    assert lin5.modes == ("capsize", "capsize", "capsize", "castering",
                          "bounce", "bounce", "pitch", "pitch")
    assert lin5.dropped_coupling < 1e-10
    # the structure of a second-order system: dq/dt = u
    np.testing.assert_array_equal(lin5.A[:4, :4], 0)
    np.testing.assert_allclose(lin5.A[:4, 4:], np.eye(4), atol=1e-12)
    # lateral and in-plane motions decouple at the symmetric reference
    lat, inp = [0, 2, 4, 6], [1, 3, 5, 7]
    assert np.abs(lin5.A[np.ix_(lat, inp)]).max() < 1e-9
    assert np.abs(lin5.A[np.ix_(inp, lat)]).max() < 1e-9


def test_steady_state_is_static_equilibrium(lin5):
    """The suspensions carry the weight: spring forces balance the contact loads."""
    p = Parameters()
    q = dict(zip(COORDINATES, lin5.q0))
    assert q["phi2"] == q["delta"] == q["psi2"] == 0.0
    assert np.cos(q["eta5"]) == pytest.approx(1.0) and np.cos(q["eta7"]) == pytest.approx(1.0)
    assert q["s43"] < 0 < q["theta62"]          # both suspensions compressed by the weight
    assert lin5.qd0[COORDINATES.index("x2")] == 5.0
    eqs = _equations("scooter", None, False)
    red = eqs[3]
    _qdd, lam, _M = red.fun.accelerations(lin5.q0.astype(complex), lin5.qd0.astype(complex),
                                          red.p, red.u_in)
    assert np.abs(_qdd.real).max() < 1e-9
    assert -(lam[0] + lam[1]).real == pytest.approx(p.total_mass * p.grav, rel=1e-9)


def test_complex_step_agrees_with_central_differences(lin5):
    eqs = _equations("scooter", None, False)
    red: ReducedEquations = eqs[3]
    x0 = red.reference(5.0)
    k = red.state_names.index("delta")
    h = 1e-6
    xp, xm = x0.copy(), x0.copy()
    xp[k] += h
    xm[k] -= h
    fd = (red.rhs(xp).real - red.rhs(xm).real) / (2 * h)
    cs = red.jacobian(x0, [k])[:, 0]
    np.testing.assert_allclose(cs, fd, rtol=1e-5, atol=1e-6)


def test_dependent_coordinates_follow_to_first_order():
    """Issue 15: under the complex step the position problem carries the derivative.

    ``dq/dq_k`` through ``C(q) = 0`` (complex step) equals central differences
    for every dependent coordinate, the contact angles of the toroidal wheels
    included, and ``C_q dq/dq_k = 0``.
    """
    eqs = _equations("scooter", None, False)
    red: ReducedEquations = eqs[3]
    x0 = red.reference(5.0)
    h = 1e-6
    for name in ("phi2", "theta62", "delta", "s43"):
        k = red.state_names.index(name)
        cs = _coordinate_derivative(red, x0, k)
        xp, xm = x0.copy(), x0.copy()
        xp[k] += h
        xm[k] -= h
        fd = (red.coordinates(xp[:red.n_q]).real - red.coordinates(xm[:red.n_q]).real) / (2 * h)
        np.testing.assert_allclose(cs, fd, rtol=1e-6, atol=1e-8)
        _C, Cq = red.fun.constraint_values(red.coordinates(x0[:red.n_q]), red.p, red.u_in)
        assert np.abs(Cq.real @ cs).max() < 1e-12
    # a suspension stroke moves the deck and the contact angles: the derivative is not zero
    cs = _coordinate_derivative(red, x0, red.state_names.index("s43"))
    assert abs(cs[COORDINATES.index("theta2")]) > 0.5
    cs = _coordinate_derivative(red, x0, red.state_names.index("phi2"))
    assert abs(cs[COORDINATES.index("eta5")]) > 0.5


def test_in_plane_modes_do_not_depend_on_speed(sweep):
    inp = sweep.mode("bounce"), sweep.mode("pitch")
    for lam in inp:
        np.testing.assert_allclose(lam, lam[[0]].repeat(len(sweep.speeds), axis=0), atol=1e-8)
        assert np.all(lam.real < 0) and np.all(np.abs(lam.imag) > 10)


def test_scooter_is_not_self_stable(sweep):
    """One real lean mode stays unstable from 0 to 15 m/s (book section 9.3)."""
    assert sweep.stable == []
    assert np.all(sweep.eigenvalues.real.max(axis=1) > 1.0)
    # standstill: two inverted-pendulum pairs +-s
    lat0 = np.sort(sweep.eigenvalues[0, :4].real)
    np.testing.assert_allclose(lat0[:2], -lat0[2:][::-1], rtol=1e-9)
    # the weave pair splits near 3.2 m/s; one of its real (capsize) roots becomes stable
    # near 4.2 m/s
    assert sweep.critical["capsize"] == [pytest.approx(4.2006, abs=1e-3)]
    assert sweep.critical["weave"] == []
    # at high speed capsize and castering merge into one oscillatory steer mode
    hi = sweep.eigenvalues[-1]
    assert abs(hi[2].imag) > 1 and hi[2] == pytest.approx(np.conj(hi[3]))


def test_naming_rules():
    lam, names = name_lateral([-14.0, -0.3, -0.7 + 4j, -0.7 - 4j], [400.0, 0.4, 1.3, 1.3])
    assert names == ("weave", "weave", "capsize", "castering")
    np.testing.assert_allclose(lam, [-0.7 + 4j, -0.7 - 4j, -0.3, -14.0])
    # standstill: two +-s pairs, the steer-dominated one castering
    lam, names = name_lateral([3.0, -3.0, 5.0, -5.0], [0.5, 0.5, 40.0, 40.0])
    np.testing.assert_allclose(lam, [5, 3, -3, -5])
    assert names == ("castering", "capsize", "capsize", "castering")
    # no steer-dominated real root: no castering
    assert name_lateral([1.7, -0.6, -4.7, -9.0], [0.2, 0.4, 1.0, 1.9])[1] == ("capsize",) * 4
    with pytest.raises(ValueError, match="4 eigenvalues"):
        name_lateral([1.0, 2.0], [1.0, 1.0])


# The names chapter 9 gives the scooter's lateral roots (book section 9.3).
CHAPTER_9_NAMES = {
    1.0: ("weave", "weave", "capsize", "castering"),
    3.0: ("weave", "weave", "capsize", "castering"),
    5.0: ("capsize", "capsize", "capsize", "castering"),
    10.0: ("weave", "weave", "capsize", "capsize"),
}


def test_single_speed_names_match_chapter_9_and_the_sweep():
    """Issue 15: names from the eigenvectors at one speed; the sweep gives the same."""
    speeds = np.linspace(0.0, 10.0, 41)
    result = eigenvalues_vs_speed("scooter", speeds, refine=False, progress=False)
    assert result.names.shape == (41, 8)
    for v, expected in CHAPTER_9_NAMES.items():
        lin = linearise("scooter", v, progress=False)
        assert lin.modes[:4] == expected
        assert lin.modes[4:] == ("bounce", "bounce", "pitch", "pitch")
        k = int(np.argmin(np.abs(result.speeds - v)))
        # the same roots carry the same names in the sweep
        for z, name in zip(lin.eigenvalues, lin.modes):
            j = int(np.argmin(np.abs(result.eigenvalues[k] - z)))
            assert abs(result.eigenvalues[k, j] - z) < 1e-9
            assert result.names[k, j] == name
    # a column changes name only where its root changes nature (real <-> complex)
    lat = result.eigenvalues[:, :4]
    cplx = np.abs(lat.imag) > 1e-9
    for j in range(4):
        for k in range(1, 41):
            if result.names[k, j] != result.names[k - 1, j] and result.speeds[k] > 0.5:
                assert cplx[k, j] != cplx[k - 1, j], (result.speeds[k], j)


def test_bounce_is_the_in_phase_pair(lin5):
    """Bounce: deck heave dominates its pitch (times half the wheelbase); pitch: the reverse."""
    eqs = _equations("scooter", None, False)
    red = eqs[3]
    x0 = red.reference(5.0)
    cols = [red.state_names.index(c) for c in ("theta62", "s43")]
    Jq = np.column_stack([_coordinate_derivative(red, x0, k) for k in cols])
    sh = [lin5.state_names.index(c) for c in ("theta62", "s43")]
    half = Parameters().w / 2
    ratio = {}
    for z, name, vec in zip(lin5.eigenvalues, lin5.modes, lin5.eigenvectors.T):
        if name in ("bounce", "pitch"):
            heave = abs(Jq[COORDINATES.index("z2")] @ vec[sh])
            pitch = abs(Jq[COORDINATES.index("theta2")] @ vec[sh]) * half
            ratio[name] = heave / (heave + pitch)
    assert ratio["bounce"] > 0.5 > ratio["pitch"]


def test_matrix_pencil_recovers_exponentials():
    t = np.arange(400) * 0.005
    y = np.vstack([2 * np.exp(-4.3 * t) * np.cos(28.5 * t) + np.exp(-3.8 * t) * np.sin(63.3 * t),
                   np.exp(-4.3 * t) * np.sin(28.5 * t) - 0.5 * np.exp(-3.8 * t) * np.cos(63.3 * t)])
    s, amp = matrix_pencil(y, 0.005, 4)
    np.testing.assert_allclose(s, [-3.8 + 63.3j, -4.3 + 28.5j, -4.3 - 28.5j, -3.8 - 63.3j],
                               rtol=1e-10)
    np.testing.assert_allclose(amp[0, 1], 1.0, rtol=1e-8)
    with pytest.raises(ValueError, match="order"):
        matrix_pencil(y[:, :6], 0.005, 4)


def test_in_plane_roots_match_the_nonlinear_settling_transient():
    """Issue 15: bounce and pitch of the linearisation vs the nonlinear constant-speed run.

    Before the fix they were -4.2971 +- 28.801i and -3.7998 +- 63.473i, 1 % and
    0.3 % off; the fit of the free settling (numba backend, DOP5, rtol 1e-11)
    recovers the roots to a few 1e-5.
    """
    fit = settling_fit(5.0, t_end=4.0, window=(0.6, 3.0))
    assert fit.relative_error.max() < 1e-3
    # every signal alone tells the same story
    for row in fit.per_signal:
        rows = np.argsort(-row.imag)
        np.testing.assert_allclose(row[rows], fit.predicted[np.argsort(-fit.predicted.imag)],
                                   rtol=1e-3)
    assert np.abs(fit.predicted.imag).min() > 28 and np.abs(fit.predicted.imag).max() < 64


@pytest.mark.parametrize("speed", [2.0, 5.0, 10.0])
def test_every_lateral_root_matches_a_nonlinear_run_along_its_eigenvector(speed):
    """Issue 15: start on each lateral eigenvector; rate and frequency within 1e-4
    (the issue asks for 1 %)."""
    lin = linearise("scooter", speed, progress=False)
    done = set()
    for j in range(4):
        lam = lin.eigenvalues[j]
        if any(abs(lam - np.conj(lin.eigenvalues[i])) < 1e-12 for i in done):
            continue                                    # the conjugate of a pair already run
        done.add(j)
        t_end = 2.5 if lam.real > 0 else float(np.clip(4.0 / abs(lam.real), 0.6, 2.5))
        run = perturbation_run("scooter", speed, roll=1e-5, along_mode=j, t_end=t_end,
                               t_fit=0.2, backend="numba")
        assert run.relative_error < 1e-4, (speed, j, lam, run.fitted)
        if lam.imag != 0:
            assert run.frequency_error < 1e-4, (speed, j, lam, run.fitted)
        assert np.abs(run.roll).max() < 1e-2              # the linear regime
    assert len(done) == (3 if lin.eigenvalues[0].imag != 0 else 4)


def test_tracking_follows_crossing_branches():
    v = np.linspace(0, 1, 11)
    lam = np.column_stack([v - 0.5, 0.5 - v])         # two lines crossing at v = 0.5
    shuffled = np.sort(lam, axis=1)                     # the sort swaps them after the crossing
    tracked, _ = track(shuffled, v, [[0, 1]])
    np.testing.assert_allclose(np.sort(tracked[0]), np.sort(lam[0]))
    assert np.all(np.diff(tracked[:, 0]) > 0) or np.all(np.diff(tracked[:, 0]) < 0)


def test_nonlinear_roll_perturbation_grows_at_the_predicted_rate():
    """Item 4 of the issue: full equations, small roll, growth rate within 5 %."""
    run = perturbation_run("scooter", 5.0, roll=1e-6, t_end=2.5, t_fit=1.2)
    assert run.predicted.real > 1.0
    assert run.relative_error < 0.05
    assert np.abs(run.roll[-1]) > 10 * 1e-6       # it grew, and stayed small (linear regime)
    assert np.abs(run.roll).max() < 1e-3


def test_nonlinear_decay_in_the_stable_range():
    """The bicycle at 5 m/s (self-stable): a perturbation along capsize decays at its rate."""
    run = perturbation_run("benchmark-bicycle", 5.0, roll=1e-5, along_mode="capsize",
                           t_end=3.0, t_fit=0.5)
    assert run.predicted.real < 0
    assert run.relative_error < 0.05


def test_parse_speeds():
    np.testing.assert_allclose(parse_speeds("0:10:3"), [0, 5, 10])
    np.testing.assert_allclose(parse_speeds("4.5, 6"), [4.5, 6])
    for bad in ("1:2", "a,b", "-1,2", "5:1:3", "0:1:0"):
        with pytest.raises(cli.UsageError):
            parse_speeds(bad)


def test_command_line_benchmark(tmp_path, capsys):
    out, png = tmp_path / "bike.npz", tmp_path / "bike.png"
    rc = cli.main(["stability", "--model", "benchmark-bicycle", "--speeds", "0:10:11",
                   "--output", str(out), "--plot", str(png), "--quiet"])
    assert rc == 0
    data = np.load(out)
    assert data["speeds"].shape == (11,)
    assert data["eigenvalues"].shape == (11, 4) and np.iscomplexobj(data["eigenvalues"])
    assert data["modes"].shape == (11, 4)
    assert list(data["modes"][5]) == ["weave", "weave", "capsize", "castering"]
    assert list(data["modes"][0]) == ["castering", "capsize", "capsize", "castering"]
    assert list(data["columns"]) == ["weave", "weave", "capsize", "castering"]
    meta = json.loads(str(data["meta"]))
    assert meta["critical_speeds"]["weave"][0] == pytest.approx(4.29238253634111, abs=1e-8)
    assert meta["parameters"]["w"] == 1.02
    assert png.stat().st_size > 10_000
    assert "self-stable for 4.29238 < v < 6.02426" in capsys.readouterr().out


def test_command_line_errors(tmp_path, capsys):
    base = ["stability", "--model", "benchmark-bicycle", "--output", str(tmp_path / "x.npz")]
    assert cli.main(base + ["--speeds", "fast"]) == 2
    assert cli.main(base + ["--set", "wheelbase=1"]) == 2
    assert cli.main(["stability", "--model", "scooter", "--set", "nope=1", "--output",
                     str(tmp_path / "x.npz")]) == 2
    assert cli.main(["stability", "--output", str(tmp_path / "x.txt")]) == 2
    assert "error:" in capsys.readouterr().err
