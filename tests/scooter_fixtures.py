"""Fixtures shared by the core tests (imported by the test modules that use them)."""
import numpy as np
import pytest

from scooter.backends import get_backend
from scooter.models.initial import scooter_initial_state
from scooter.models.model import scooter_model
from scooter.models.parameters import Parameters


@pytest.fixture(scope="session")
def model():
    return scooter_model(progress=False)


@pytest.fixture(scope="session")
def lambdify_backend(model):
    return get_backend("lambdify", model, progress=False)


@pytest.fixture(scope="session")
def thesis_state(lambdify_backend):
    """``(q0, qd0)`` of the thesis' initial conditions at v = 5 m/s."""
    return scooter_initial_state(lambdify_backend, Parameters(), 5.0, np.zeros(8))
