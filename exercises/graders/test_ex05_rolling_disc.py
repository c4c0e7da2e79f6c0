"""Grader for exercise 5: the nonholonomic rolling constraint of a disc."""
import numpy as np
import pytest
from scipy.linalg import expm

from _grading import array, check, close, exercise, skew

ex = exercise("ex05_rolling_disc")
E = np.eye(3)
R = 0.3
RNG = np.random.default_rng(5)
STATES = [(np.r_[RNG.uniform(-1, 1, 3), RNG.uniform(-1.0, 1.0, 3)], RNG.uniform(-2, 2, 6)) for _ in range(3)]


def rot(axis, angle):
    return expm(angle * skew(E["xyz".index(axis)]))


def disc_rotation(q):
    return rot("z", q[3]) @ rot("x", q[4]) @ rot("y", q[5])


def rim(q, n=720):
    """Points of the rim of the disc (global), the disc plane being local x-z."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    local = R * np.stack([np.cos(a), np.zeros_like(a), np.sin(a)])
    return q[:3, None] + disc_rotation(q) @ local


def material_contact_velocity(q, qd, h=1e-6):
    """Velocity of the disc's material point now at the contact, by finite differences."""
    p = ex.contact_point(q, R)
    p = array(p, (3,), "contact_point(q, R)")
    local = disc_rotation(q).T @ (p - q[:3])  # fixed in the disc

    def where(t):
        qt = q + t * qd
        return qt[:3] + disc_rotation(qt) @ local
    return (where(h) - where(-h)) / (2 * h)


@pytest.mark.points(2)
def test_contact_point_is_lowest_rim_point():
    """The contact point lies on the rim and is its lowest point."""
    for q, _ in STATES:
        p = array(ex.contact_point(q, R), (3,), "contact_point(q, R)")
        pts = rim(q)
        lowest = pts[:, np.argmin(pts[2])]
        close(p, lowest, f"contact point at q = {np.round(q, 2)}", atol=2e-3,
              hint="it is r - R Rz(psi) Rx(theta) e_z: the lowest point of the tilted disc")
        normal = disc_rotation(q)[:, 1]
        check(abs(np.linalg.norm(p - q[:3]) - R) < 1e-9 and abs((p - q[:3]) @ normal) < 1e-9,
              "the contact point must be on the rim: at distance R from the centre, in the plane of the disc")


@pytest.mark.points(1)
def test_holonomic_constraint():
    """C(q) is the height of the contact point: 0 for an upright disc at z = R, positive when lifted."""
    q = np.array([0.2, -0.1, R, 0.5, 0.0, 1.0])
    close(ex.holonomic_constraint(q, R), 0.0, "C for an upright disc with its centre at z = R", atol=1e-12)
    q = np.array([0.0, 0.0, 0.5, 0.3, 0.4, 0.0])
    close(ex.holonomic_constraint(q, R), 0.5 - R * np.cos(0.4), "C for a leaning disc", atol=1e-12,
          hint="C = z - R cos(theta): positive when the disc is above the ground")


@pytest.mark.points(1)
def test_B_shape():
    """B_matrix returns a (2, 6) array."""
    array(ex.B_matrix(STATES[0][0], R), (2, 6), "B_matrix(q, R)")


@pytest.mark.points(2)
def test_upright_disc_rolls_forward():
    """An upright disc heading along x rolls with xdot = R phidot; a skid is not allowed."""
    q = np.array([0.0, 0.0, R, 0.0, 0.0, 0.3])
    B = array(ex.B_matrix(q, R), (2, 6), "B_matrix(q, R)")
    rolling = np.array([R * 2.0, 0, 0, 0, 0, 2.0])
    close(B @ rolling, [0.0, 0.0], "B @ qdot for rolling forward (xdot = R phidot)", atol=1e-12, reveal=True,
          hint="a positive spin about the local y axis moves the centre towards +x; check the sign of "
               "the phidot column")
    skid = np.array([1.0, 0, 0, 0, 0, 0])
    check(np.linalg.norm(B @ skid) > 0.5, "sliding sideways without spinning (xdot = 1, phidot = 0) must "
                                          "violate the constraint, but B @ qdot is nearly zero")
    q = np.array([0.0, 0.0, R, np.pi / 2, 0.0, 0.3])
    close(array(ex.B_matrix(q, R), (2, 6), "B_matrix") @ [0, R * 2.0, 0, 0, 0, 2.0], [0.0, 0.0],
          "B @ qdot for rolling along y (psi = pi/2, ydot = R phidot)", atol=1e-12)


@pytest.mark.points(3)
def test_B_is_contact_point_velocity():
    """B @ qdot equals the horizontal velocity of the material contact point (finite differences)."""
    for q, qd in STATES:
        B = array(ex.B_matrix(q, R), (2, 6), "B_matrix(q, R)")
        v = material_contact_velocity(q, qd)
        close(B @ qd, v[:2], f"B @ qdot at q = {np.round(q, 2)}", rtol=1e-6, atol=1e-7,
              hint="v_P = rdot + omega x (r_P - r): check the order of the cross product and the "
                   "axes of psi, theta and phi")
