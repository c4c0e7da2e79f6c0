"""Parameters: thesis values, derived values, validation with clear messages."""
import math

import pytest

from scooter.models.parameters import PARAMETER_NAMES, Parameters


def test_thesis_values_and_derived():
    p = Parameters()
    assert p.total_mass == pytest.approx(87.25)
    assert p["lambda"] == pytest.approx(math.pi / 10) and p.lambda_ == p["lambda"]
    assert p.z43 == pytest.approx(0.5164, abs=5e-5)
    assert p.eR == pytest.approx(0.2 * 0.096) and p.eF == pytest.approx(0.2 * 0.105)
    assert p.z54 == p.RF
    assert p.k6 == pytest.approx(53.43e3 * 0.115**2)
    assert p.d6 == pytest.approx(545.8 * 0.115**2)
    assert len(p.vector()) == len(PARAMETER_NAMES)


def test_derived_follow_unless_given():
    p = Parameters(RF=0.2)
    assert p.eF == pytest.approx(0.04) and p.z54 == 0.2
    q = Parameters(RF=0.2, eF=0.01)
    assert q.eF == 0.01
    r = q.replace(RR=0.1)
    assert r.eF == 0.01 and r.eR == pytest.approx(0.02)


@pytest.mark.parametrize("changes, words", [
    ({"m8": 0.0}, "parameter m8 must be > 0"),
    ({"m2": -1}, "parameter m2 must be > 0"),
    ({"RF": -0.1}, "parameter RF must be > 0"),
    ({"RR": float("nan")}, "parameter RR must be a finite number"),
    ({"k4": float("inf")}, "parameter k4 must be a finite number"),
    ({"eR": 0.2}, "eR (the rear tyre's tube radius) must be smaller than RR"),
    ({"I3xz": 1.0}, "inertia tensor of body 3"),
    ({"lambda": 2.0}, "parameter lambda must be in (-pi/2, pi/2)"),
    ({"mass": 1.0}, "unknown parameter 'mass'"),
    ({"m3": "heavy"}, "parameter m3 must be a number"),
])
def test_bad_values_name_the_parameter(changes, words):
    with pytest.raises(ValueError) as err:
        Parameters(**changes)
    assert words in str(err.value)


def test_semidefinite_inertia_is_accepted():
    # body 4's tensor is singular (Ixx Izz = Ixz^2): positive semi-definite, allowed
    Parameters(I4xx=0.002, I4zz=0.0005, I4xz=0.001)
