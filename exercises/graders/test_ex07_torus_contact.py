"""Grader for exercise 7: toroidal wheel contact point, tangents and contact velocity."""
import numpy as np
import pytest
from scipy.linalg import expm

from _grading import array, check, close, exercise, pair, skew

ex = exercise("ex07_torus_contact")
E = np.eye(3)
R, e = 0.105, 0.021  # front wheel: RF and eF = 0.2 RF
RNG = np.random.default_rng(7)
CASES = [(RNG.uniform(-1, 1, 3), expm(skew(RNG.uniform(-1, 1, 3))), *RNG.uniform(0, 2 * np.pi, 2))
         for _ in range(3)]


def point(r, A, xi, eta):
    return array(ex.contact_point(r, A, xi, eta, R, e), (3,), "contact_point(r, A, xi, eta, R, e)")


def reference_point(r, A, xi, eta):
    """Independent parametrisation of the torus: circle of radius R in the x-z plane, tube e."""
    radial = np.array([np.cos(xi), 0.0, -np.sin(xi)])  # Ry(xi) e_x
    return r + A @ ((R + e * np.cos(eta)) * radial + e * np.sin(eta) * E[1])


@pytest.mark.points(2)
def test_point_on_torus():
    """The contact point lies on the tyre torus (distance e from the wheel's centre circle)."""
    for r, A, xi, eta in CASES:
        p = A.T @ (point(r, A, xi, eta) - r)
        tube = np.hypot(np.hypot(p[0], p[2]) - R, p[1])
        check(abs(tube - e) < 1e-12, f"the point at xi = {xi:.3g}, eta = {eta:.3g} is at distance {tube:.6g} "
                                     f"from the centre circle, not e = {e}: check the R and e terms")
        close(point(r, A, xi, eta), reference_point(r, A, xi, eta), f"contact point at xi = {xi:.3g}, "
              f"eta = {eta:.3g}", atol=1e-12, hint="r + A Ry(xi) (R, 0, 0) + A Ry(xi) Rz(eta) (e, 0, 0)")


@pytest.mark.points(2)
def test_upright_wheel_touches_at_lowest_point():
    """Upright wheel, xi = pi/2, eta = 0: the contact is R + e below the centre, tangents horizontal."""
    r = np.array([0.3, 0.1, R + e])
    for psi in (0.0, 0.8):
        A = expm(psi * skew(E[2]))
        close(point(r, A, np.pi / 2, 0.0), r - [0, 0, R + e], f"contact point of the upright wheel (psi = {psi})",
              atol=1e-12, hint="Ry(pi/2) turns (1, 0, 0) into (0, 0, -1): the lowest point")
        tL, tT = pair(ex.tangents(A, np.pi / 2, 0.0, R, e), "tangents(A, pi/2, 0, R, e)")
        tL, tT = array(tL, (3,), "tL"), array(tT, (3,), "tT")
        check(abs(tL[2]) < 1e-12 and abs(tT[2]) < 1e-12,
              f"at the lowest point both tangents must be horizontal, got tL_z = {tL[2]:.3g}, tT_z = {tT[2]:.3g}")
        close(tL, -(R + e) * (A @ E[0]), "tL at the lowest point", atol=1e-12,
              hint="increasing xi moves the contact backwards along the wheel")


@pytest.mark.points(3)
def test_tangents_are_derivatives():
    """tL = d r_P / d xi and tT = d r_P / d eta (finite differences of the torus)."""
    h = 1e-6
    for r, A, xi, eta in CASES:
        out = ex.tangents(A, xi, eta, R, e)
        tL, tT = pair(out, "tangents(A, xi, eta, R, e)")
        tL, tT = array(tL, (3,), "tL"), array(tT, (3,), "tT")
        dxi = (reference_point(r, A, xi + h, eta) - reference_point(r, A, xi - h, eta)) / (2 * h)
        deta = (reference_point(r, A, xi, eta + h) - reference_point(r, A, xi, eta - h)) / (2 * h)
        close(tL, dxi, f"tL at xi = {xi:.3g}, eta = {eta:.3g}", rtol=1e-6, atol=1e-9,
              hint="tL = A (-(R + e cos eta) sin xi, 0, -(R + e cos eta) cos xi)")
        close(tT, deta, f"tT at xi = {xi:.3g}, eta = {eta:.3g}", rtol=1e-6, atol=1e-9,
              hint="tT = A (-e sin eta cos xi, e cos eta, e sin eta sin xi)")


@pytest.mark.points(2)
def test_contact_velocity_of_material_point():
    """v_P is the velocity of the wheel's material point at the contact (finite differences)."""
    h = 1e-6
    for (r, A, xi, eta), (rdot, w) in zip(CASES, RNG.uniform(-3, 3, (3, 2, 3))):
        local = A.T @ (reference_point(r, A, xi, eta) - r)  # fixed in the wheel

        def where(t):
            return r + t * rdot + A @ expm(t * skew(w)) @ local
        expected = (where(h) - where(-h)) / (2 * h)
        got = ex.contact_velocity(rdot, A, w, xi, eta, R, e)
        close(got, expected, f"contact velocity at xi = {xi:.3g}, eta = {eta:.3g}", rtol=1e-6, atol=1e-8,
              hint="v_P = rdot + A (w x rbar) with w in local components: cross first, then rotate with A")
