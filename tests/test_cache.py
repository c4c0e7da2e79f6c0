"""The on-disk cache of derived expressions: reuse, atomic writes, corrupt files rebuilt."""
import pickle
import sys
import time
import types

import pytest
import sympy as sp

from scooter.toolkit import cache
from scooter.toolkit.kinematics import Frame
from scooter.toolkit.newton_euler import RigidBody, inertia_tensor
from scooter.toolkit.system import MultibodySystem


@pytest.fixture
def tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SCOOTER_CACHE_DIR", str(tmp_path))
    return tmp_path


def _pendulum(length=1):
    th, u, t = sp.Symbol("theta"), sp.Symbol("u"), sp.Symbol("t")
    m, g = sp.symbols("m g")
    s = MultibodySystem("pendulum", [th], [u], t, [m, g])
    F = Frame.ground().rotated("y", th, s.rates)
    s.add_body(RigidBody("bob", F, F.to_global([0, 0, -length]), m, inertia_tensor(0, 0, 0)))
    s.add_gravity(g)
    return s


def test_second_derivation_is_read_from_disk(tmp_cache, capsys):
    first = _pendulum().derive(progress=True)
    assert "done in" in capsys.readouterr().err
    files = list(tmp_cache.glob("derived-*.pkl"))
    assert len(files) == 1
    second = _pendulum().derive(progress=True)
    assert capsys.readouterr().err == ""            # nothing derived again
    assert second.key == first.key and second.L == first.L
    # a different model has a different key and a file of its own
    _pendulum(length=2).derive(progress=False)
    assert len(list(tmp_cache.glob("derived-*.pkl"))) == 2


def test_corrupt_cache_file_is_rebuilt(tmp_cache, capsys):
    model = _pendulum().derive(progress=False)
    (path,) = tmp_cache.glob("derived-*.pkl")
    path.write_bytes(b"\x80\x04 this is not a pickle")
    again = _pendulum().derive(progress=False)
    assert "corrupt" in capsys.readouterr().err
    assert again.L == model.L
    key, obj = pickle.loads(path.read_bytes())      # rewritten, readable
    assert key == model.key


def _class_of_the_flat_layout():
    """A class that pickles as ``scooter.system.DerivedModel``: where it was before issue 14."""
    old = types.ModuleType("scooter.system")
    DerivedModel = type("DerivedModel", (), {"__module__": "scooter.system"})
    old.DerivedModel = DerivedModel
    return old, DerivedModel


class _FlatLayoutGone:
    """A finder that says ``scooter.system`` is not there, whatever else is installed."""

    @staticmethod
    def find_spec(name, path=None, target=None):
        if name == "scooter.system":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


def test_an_entry_naming_a_module_that_moved_is_rebuilt(tmp_cache, capsys, monkeypatch):
    """A derived model pickled before ``system.py`` moved to ``scooter/toolkit/`` (issue 14.1).

    Unpickling it fails to import ``scooter.system``: one line says the entry is
    stale, the model is derived again and the entry rewritten, no traceback.
    """
    monkeypatch.setattr(sys, "meta_path", [_FlatLayoutGone] + sys.meta_path)
    model = _pendulum().derive(progress=False)
    (path,) = tmp_cache.glob("derived-*.pkl")
    old, DerivedModel = _class_of_the_flat_layout()
    sys.modules["scooter.system"] = old
    try:
        data = pickle.dumps((model.key, DerivedModel()), protocol=pickle.HIGHEST_PROTOCOL)
    finally:
        del sys.modules["scooter.system"]
    assert b"scooter.system" in data and b"toolkit" not in data
    path.write_bytes(data)
    with pytest.raises(ModuleNotFoundError):        # what a plain pickle.load would raise
        pickle.loads(data)
    assert cache.load("derived", model.key) is None
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "stale" in err and "scooter.system" in err, err
    assert not path.exists()                        # removed, so the next run rebuilds it
    path.write_bytes(data)
    again = _pendulum().derive(progress=False)      # the same through derive: rebuilt
    assert "stale" in capsys.readouterr().err
    assert again.L == model.L
    key, obj = pickle.loads(path.read_bytes())      # rewritten with the class's new path
    assert key == model.key and type(obj).__module__ == "scooter.toolkit.system"


def test_the_key_of_a_derived_model_names_the_module_of_its_class(monkeypatch):
    """Moving ``DerivedModel`` to another module changes every key: old entries are not read."""
    from scooter.toolkit import system
    key = _pendulum().definition_key()
    monkeypatch.setattr(system.DerivedModel, "__module__", "scooter.system")
    assert _pendulum().definition_key() != key


def test_atomic_write_leaves_no_temporary_files(tmp_cache):
    cache.store("demo", "a" * 64, {"x": 1})
    assert cache.load("demo", "a" * 64) == {"x": 1}
    assert not list(tmp_cache.glob("*.tmp"))
    assert len(cache.clear().removed) >= 1 and not list(tmp_cache.iterdir())


def test_scooter_derivation_cached(tmp_cache):
    from scooter.models.model import scooter_model
    t0 = time.perf_counter()
    cold = scooter_model(progress=False)
    t_cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    warm = scooter_model(progress=False)
    t_warm = time.perf_counter() - t0
    assert warm.key == cold.key and warm.Ddot_qd.shape == (12, 1)
    assert t_warm < t_cold


def test_scooter_index_finds_the_model_without_building_it(tmp_cache, monkeypatch):
    from scooter.models import model as model_module
    cold = model_module.scooter_model(progress=False)
    assert len(list(tmp_cache.glob("scooter-index-*.pkl"))) == 1

    def no_build():
        raise AssertionError("the cached model should be found without building the system")
    build = model_module.build_scooter
    monkeypatch.setattr(model_module, "build_scooter", no_build)
    monkeypatch.setattr(model_module, "_IN_MEMORY", {})     # from disk, not from memory
    assert model_module.scooter_model(progress=False).key == cold.key
    monkeypatch.setattr(model_module, "build_scooter", build)
    # an index pointing to a removed derived file is rebuilt from the definition
    for f in tmp_cache.glob("derived-*.pkl"):
        f.unlink()
    monkeypatch.setattr(model_module, "_IN_MEMORY", {})
    assert model_module.scooter_model(progress=False).key == cold.key
    assert len(list(tmp_cache.glob("derived-*.pkl"))) == 1
