"""Results cached by content (scooter.analysis.result_cache): the linearisations behind the
sweeps of chapters 9 and 11 come from the cache only when they are what a fresh computation
gives; a change of the package's sources, of a parameter or of the speed is another entry,
and an entry that is damaged or not one is recomputed."""
import json
import random
import shutil

import numpy as np
import pytest

from scooter.analysis import result_cache
from scooter.analysis.control import roll_rate_design
from scooter.analysis.stability import eigenvalues_vs_speed, linearise
from scooter.toolkit import cache

RNG = random.Random()  # a fresh point every run; the failure message names it


def _same(a, b, what):
    for name, x in vars(a).items():
        y = getattr(b, name)
        if isinstance(x, np.ndarray):
            scale = max(1.0, float(np.abs(x).max()))
            np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-12 * scale,
                                       err_msg=f"{what}: {name}")
        else:
            assert x == y, f"{what}: {name} {x!r} != {y!r}"


def test_a_cached_linearisation_is_a_fresh_one():
    model = RNG.choice(["scooter", "benchmark-bicycle"])
    speed = round(RNG.uniform(0.0, 12.0), 3)
    params = {"scooter": {"m8": round(RNG.uniform(40.0, 100.0), 2)},
              "benchmark-bicycle": {"w": round(RNG.uniform(0.9, 1.2), 3)}}[model]
    what = f"{model} at {speed} m/s with {params}"
    linearise(model, speed, params, progress=False)                 # stored (or already there)
    hit = linearise(model, speed, params, progress=False)
    with result_cache.disabled():
        fresh = linearise(model, speed, params, progress=False)
    assert linearise(model, speed, params, progress=False, use_cache=False).speed == speed
    _same(fresh, hit, what)
    assert type(hit.modes) is tuple and type(hit.state_names) is tuple
    # another parameter value is another entry (not the one above)
    other = linearise(model, speed, {k: v * 1.3 for k, v in params.items()}, progress=False)
    assert np.abs(other.eigenvalues - hit.eigenvalues).max() > 1e-3, what


def test_cached_sweeps_print_what_fresh_ones_do():
    """A sweep and a control design (chapters 9 and 11) from the cache print the numbers a
    fresh computation prints."""
    speeds = sorted(RNG.sample([round(0.5 * k, 1) for k in range(1, 21)], 4))
    cached = eigenvalues_vs_speed("benchmark-bicycle", speeds, progress=False)
    design = roll_rate_design("scooter", speeds[-1:], gain=50.0)
    with result_cache.disabled():
        fresh = eigenvalues_vs_speed("benchmark-bicycle", speeds, progress=False)
        fresh_design = roll_rate_design("scooter", speeds[-1:], gain=50.0)
    assert cached.summary() == fresh.summary(), speeds
    np.testing.assert_allclose(cached.eigenvalues, fresh.eigenvalues, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(design.closed_loop, fresh_design.closed_loop, rtol=1e-12,
                               atol=1e-12)


def test_the_key_follows_the_package_sources(tmp_path, monkeypatch):
    copy = tmp_path / "scooter"
    shutil.copytree(result_cache._ROOT, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(result_cache, "_ROOT", copy)
    monkeypatch.setattr(result_cache, "_DIGEST", {})
    before = result_cache.code_digest()
    assert result_cache.code_digest() == before
    target = copy / "models" / "parameters.py"
    target.write_text(target.read_text() + "\n# a change\n")
    assert result_cache.code_digest() != before
    (copy / "faces" / "cli.py").write_text("# the drawing layer does not compute results\n")
    changed = result_cache.code_digest()
    assert result_cache.code_digest() == changed


def test_a_damaged_or_foreign_entry_is_recomputed(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SCOOTER_CACHE_DIR", str(tmp_path / "cache"))
    calls = []

    def compute():
        calls.append(1)
        return {"roots": np.array([1 + 2j, -3.0 + 0j]), "names": ["weave", "capsize"]}

    def decode(d):
        return d["roots"], tuple(d["names"])

    args = ("result-test", ["point"], compute)
    first = result_cache.cached(*args, decode=decode)
    (path,) = (tmp_path / "cache").glob("result-test-*.json")
    key = json.loads(path.read_bytes().partition(b"\n")[0])["key"]
    # damaged: the checksum fails
    path.write_bytes(path.read_bytes()[:-5] + b"xxxxx")
    again = result_cache.cached(*args, decode=decode)
    assert len(calls) == 2 and "corrupt" in capsys.readouterr().err
    # a sound entry that holds something else (valid JSON, checksum right)
    cache.store("result-test", key, {"other": 1})
    third = result_cache.cached(*args, decode=decode)
    err = capsys.readouterr().err
    assert len(calls) == 3 and "does not hold a result-test" in err and len(err.splitlines()) == 1
    for got in (again, third, result_cache.cached(*args, decode=decode)):
        np.testing.assert_array_equal(got[0], first[0])
        assert got[1] == first[1]
    assert len(calls) == 3, "a sound entry must be read, not recomputed"
    with result_cache.disabled():
        result_cache.cached(*args, decode=decode)
    assert len(calls) == 4


@pytest.mark.parametrize("speed", [-1.0, float("nan")])
def test_a_bad_speed_is_one_line(speed):
    with pytest.raises(ValueError, match="speed must be a finite number >= 0 m/s"):
        linearise("scooter", speed, progress=False)
