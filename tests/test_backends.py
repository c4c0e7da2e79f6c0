"""The backend registry: listing, errors, and a user-registered backend."""
import numpy as np
import pytest

from scooter import backends
from scooter.backends import available_backends, get_backend, register_backend
from scooter.backends.lambdify_backend import LambdifyBackend
from scooter.models.model import scooter_model
from scooter.analysis.simulate import simulate


def test_lambdify_is_registered():
    assert "lambdify" in available_backends()


def test_unknown_backend_lists_the_choices():
    with pytest.raises(ValueError, match="unknown backend 'abacus'; available backends: .*lambdify"):
        get_backend("abacus")


def test_register_a_backend_without_editing_the_package(monkeypatch):
    monkeypatch.setattr(backends, "_FACTORIES", dict(backends._FACTORIES))
    monkeypatch.setattr(backends, "_INSTANCES", {})

    class Counting(LambdifyBackend):
        """The readable backend, counting its augmented solves."""
        name = "counting"

        def __init__(self, model, **options):
            super().__init__(model, progress=False)
            self.calls = 0

        def accelerations(self, *args, **kwargs):
            self.calls += 1
            return super().accelerations(*args, **kwargs)

    register_backend("counting", Counting)
    assert "counting" in available_backends()
    with pytest.raises(ValueError, match="registered already"):
        register_backend("counting", Counting)
    result = simulate("constant-speed", backend="counting", t_end=0.05, progress=False,
                      integrator="scipy")
    be = get_backend("counting", scooter_model(progress=False))
    assert be.calls >= result.meta["n_rhs"] > 0
    reference = simulate("constant-speed", backend="lambdify", t_end=0.05, progress=False,
                         integrator="scipy")
    np.testing.assert_allclose(result.q, reference.q, rtol=0, atol=1e-12)
