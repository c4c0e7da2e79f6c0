"""The Whipple benchmark bicycle built with the toolkit (book section 9.2).

Published numbers of Meijaard, Papadopoulos, Ruina and Schwab (2007)."""
import numpy as np
import pytest
import sympy as sp

from scooter.models.bicycle import (BENCHMARK_REFERENCE, BICYCLE_COORDINATES, bicycle_model,
                                    bicycle_parameters, build_bicycle)
from scooter.toolkit.kinematics import Frame
from scooter.toolkit.newton_euler import RigidBody, inertia_tensor
from scooter.analysis.stability import benchmark_coefficients, eigenvalues_vs_speed, linearise
from scooter.toolkit.wheels import KnifeEdgeWheel, ToroidalWheel

REF = BENCHMARK_REFERENCE


@pytest.fixture(scope="module")
def coefficients():
    return benchmark_coefficients()


def test_system_counts():
    counts = build_bicycle().validate()
    assert counts == {"coordinates": 11, "holonomic": 4, "nonholonomic": 4,
                      "degrees_of_freedom": 3}
    assert bicycle_model().q == list(sp.symbols(BICYCLE_COORDINATES))


def test_knife_edge_is_the_thin_torus():
    """With e = 0 and eta = 0 the toroidal wheel's conditions are the knife edge's."""
    a, xi, eta, x, z = sp.symbols("a xi eta x z")
    q = [a, x, z, xi, eta]
    qd = sp.symbols("a_d x_d z_d xi_d eta_d")
    rates = dict(zip(q, qd))
    frame = Frame.ground().chain([("z", 0.3), ("x", a), ("y", 0.7)], rates)
    body = RigidBody("w", frame, [x, 0, z], 1, inertia_tensor(1, 2, 1))
    knife = KnifeEdgeWheel(body, 0.3, xi, q, qd)
    torus = ToroidalWheel(body, 0.3, 0, xi, eta, q, qd)
    for k_expr, t_expr in zip(knife.holonomic_constraints() + knife.nonholonomic_constraints(),
                              torus.holonomic_constraints()[:2] + torus.nonholonomic_constraints()):
        assert sp.simplify((k_expr - t_expr).subs(eta, 0)) == 0


@pytest.mark.parametrize("name", ["M", "C1", "K0", "K2"])
def test_linear_coefficients_match_the_benchmark(coefficients, name):
    np.testing.assert_allclose(coefficients[name], REF[name], rtol=0, atol=1e-9)


def test_upright_reference_geometry():
    lin = linearise("benchmark-bicycle", 4.0, progress=False)
    q = dict(zip(BICYCLE_COORDINATES, lin.q0))
    assert q["z"] == pytest.approx(0.3, abs=1e-13)           # rear wheel centre at rR
    assert q["theta"] == pytest.approx(0.0, abs=1e-13)       # frame pitch zero upright
    assert q["xiR"] == pytest.approx(np.pi / 2, abs=1e-13)   # contact at the lowest point
    assert lin.qd0[BICYCLE_COORDINATES.index("x")] == 4.0


def test_weave_and_capsize_speeds():
    result = eigenvalues_vs_speed("benchmark-bicycle", np.linspace(0.0, 10.0, 11), progress=False)
    assert result.critical["weave"] == [pytest.approx(REF["weave_speed"], abs=1e-8)]
    assert result.critical["capsize"] == [pytest.approx(REF["capsize_speed"], abs=1e-8)]
    assert result.critical["castering"] == []
    (low, high), = result.stable
    assert abs(low - REF["weave_speed"]) < 1e-8 and abs(high - REF["capsize_speed"]) < 1e-8


def test_eigenvalues_match_the_characteristic_polynomial():
    """det(M s^2 + v C1 s + g K0 + v^2 K2) = 0 at 41 speeds from 0 to 10 m/s."""
    speeds = np.linspace(0.0, 10.0, 41)
    result = eigenvalues_vs_speed("benchmark-bicycle", speeds, refine=False, progress=False)
    g = bicycle_parameters()["g"]
    M, C1, K0, K2 = (REF[k] for k in ("M", "C1", "K0", "K2"))
    for v, lam in zip(result.speeds, result.eigenvalues):
        K, C = g * K0 + v**2 * K2, v * C1
        A = np.block([[np.zeros((2, 2)), np.eye(2)],
                      [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
        expected = np.linalg.eigvals(A)
        ours = np.sort_complex(np.round(lam, 12))
        theirs = np.sort_complex(np.round(expected, 12))
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-9)
        # and they are roots of the characteristic polynomial
        for s in lam:
            det = np.linalg.det(M * s**2 + C * s + K)
            assert abs(det) < 1e-9 * max(1.0, abs(s)) ** 4 * 100


def test_published_eigenvalues_at_5_m_per_s():
    """Meijaard et al. (2007), Table 2 at v = 5 m/s."""
    lin = linearise("benchmark-bicycle", 5.0, progress=False)
    weave = lin.mode("weave")
    assert weave[0] == pytest.approx(-0.775341882 + 4.46486771j, abs=1e-8)
    assert lin.mode("capsize")[0].real == pytest.approx(-0.322866429, abs=1e-8)
    assert lin.mode("castering")[0].real == pytest.approx(-14.0783897, abs=1e-7)


def test_parameter_validation():
    with pytest.raises(ValueError, match="unknown bicycle parameter"):
        bicycle_parameters(wheelbase=1.0)
    with pytest.raises(ValueError, match="mB must be > 0"):
        bicycle_parameters(mB=-1)
