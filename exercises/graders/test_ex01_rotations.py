"""Grader for exercise 1: elementary rotations and their composition."""
import numpy as np
import pytest
from scipy.linalg import expm

from _grading import array, check, close, exercise, skew

ex = exercise("ex01_rotations")
E = np.eye(3)
AXES = {"Rx": E[0], "Ry": E[1], "Rz": E[2]}
ANGLES = [0.3, -1.2, 2.5, np.pi / 3]


def rotation(name, angle):
    return array(getattr(ex, name)(angle), (3, 3), f"{name}({angle:.3g})")


@pytest.mark.points(1)
def test_shapes():
    """Rx, Ry, Rz and zyx return (3, 3) arrays of numbers."""
    for name in AXES:
        rotation(name, 0.4)
    array(ex.zyx(0.1, 0.2, 0.3), (3, 3), "zyx(0.1, 0.2, 0.3)")


@pytest.mark.points(2)
def test_orthogonal_with_determinant_one():
    """Rotations are orthogonal (R^T R = I) with determinant +1."""
    for name in AXES:
        for a in ANGLES:
            R = rotation(name, a)
            close(R.T @ R, E, f"{name}({a:.3g})^T {name}({a:.3g})", atol=1e-12, reveal=True,
                  hint="a rotation matrix must satisfy R^T R = I: check the cos and sin entries")
            d = np.linalg.det(R)
            check(abs(d - 1) < 1e-12, f"det {name}({a:.3g}) is {d:.6g}, but a rotation has determinant +1 "
                                      "(-1 means a reflection: check the signs)")


@pytest.mark.points(1)
def test_axis_is_fixed():
    """Each elementary rotation leaves its own axis unchanged."""
    for name, axis in AXES.items():
        close(rotation(name, 0.7) @ axis, axis, f"{name}(0.7) applied to its own axis", atol=1e-12,
              hint=f"{name} rotates about the {name[1]} axis, which must not move")


@pytest.mark.points(1)
def test_group_property():
    """R(a) R(b) = R(a + b) and R(-a) is the inverse of R(a)."""
    for name in AXES:
        close(rotation(name, 0.4) @ rotation(name, 0.9), rotation(name, 1.3),
              f"{name}(0.4) {name}(0.9) compared with {name}(1.3)", atol=1e-12)
        close(rotation(name, -0.8) @ rotation(name, 0.8), E, f"{name}(-0.8) {name}(0.8)", atol=1e-12,
              reveal=True)


@pytest.mark.points(2)
def test_right_handed():
    """A positive angle turns x to y about z, y to z about x, z to x about y."""
    cases = [("Rz", E[0], E[1], "x axis into the y axis"),
             ("Rx", E[1], E[2], "y axis into the z axis"),
             ("Ry", E[2], E[0], "z axis into the x axis")]
    for name, start, end, words in cases:
        got = rotation(name, np.pi / 2) @ start
        close(got, end, f"{name}(pi/2) applied to {start}", atol=1e-12,
              hint=f"by the right-hand rule {name}(pi/2) turns the {words}; "
                   "if you got the opposite vector, your matrix is transposed (a rotation by -angle)")


@pytest.mark.points(2)
def test_matches_axis_angle_exponential():
    """Rk(a) equals the matrix exponential expm(a [e_k]x) (Rodrigues' formula)."""
    for name, axis in AXES.items():
        for a in ANGLES:
            close(rotation(name, a), expm(a * skew(axis)), f"{name}({a:.3g})", atol=1e-10,
                  hint="compare with the formula in the statement, entry by entry")


@pytest.mark.points(2)
def test_composition_order():
    """zyx(psi, theta, phi) = Rz(psi) Ry(theta) Rx(phi), in that order."""
    rng = np.random.default_rng(1)
    for psi, theta, phi in rng.uniform(-2, 2, size=(4, 3)):
        expected = expm(psi * skew(E[2])) @ expm(theta * skew(E[1])) @ expm(phi * skew(E[0]))
        close(ex.zyx(psi, theta, phi), expected, f"zyx({psi:.3g}, {theta:.3g}, {phi:.3g})", atol=1e-10,
              hint="rotations do not commute: the product must be Rz @ Ry @ Rx, in this order")


@pytest.mark.points(1)
def test_composition_heading():
    """With theta = phi = 0, the first column of zyx is the heading (cos psi, sin psi, 0)."""
    for psi in ANGLES:
        A = array(ex.zyx(psi, 0.0, 0.0), (3, 3), f"zyx({psi:.3g}, 0, 0)")
        close(A[:, 0], [np.cos(psi), np.sin(psi), 0.0], f"first column of zyx({psi:.3g}, 0, 0)", atol=1e-12,
              hint="the columns of A are the body's axes in global components")
