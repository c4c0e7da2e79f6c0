"""The benchmark command (book section 10.4): ``python -m scooter bench [--json FILE]``.

The full benchmark (10 s run, cold start compiling from scratch) takes a minute
or two; these tests run it small.
"""
import json

import pytest

from scooter.faces import bench
from scooter.faces.cli import main


def test_quick_benchmark_writes_the_documented_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    code = main(["bench", "--backends", "numba,lambdify", "--calls", "20", "--t-end", "0.1",
                 "--no-starts", "--quiet", "--json", str(out)])
    assert code == 0
    data = json.loads(out.read_text())
    assert set(data) >= {"machine", "backends", "ratios", "measured", "command"}
    assert data["command"] == ("python -m scooter bench --backends numba,lambdify --calls 20 "
                               f"--t-end 0.1 --no-starts --json {out}")
    assert data["machine"]["cores"] >= 1 and data["machine"]["numba"]
    for name in ("numba", "lambdify"):
        r = data["backends"][name]
        assert set(r) >= {"rhs_us", "run_s", "n_rhs", "n_steps", "cold_start_s", "warm_start_s"}
        assert r["rhs_us"] > 0 and r["run_s"] > 0 and r["n_steps"] > 0
        assert r["n_rhs"] >= 6 * r["n_steps"] + 2
        assert r["controlled_run_s"] > 0 and r["controlled_n_steps"] > 0
        assert r["cold_start_s"] is None and r["warm_start_s"] is None
    assert data["backends"]["numba"]["integrator"] == "compiled"
    rat = data["ratios"]
    assert rat["rhs"] == pytest.approx(data["backends"]["lambdify"]["rhs_us"]
                                       / data["backends"]["numba"]["rhs_us"])
    assert rat["rhs"] > 5 and rat["run"] > 2          # numba is much faster, even on a busy machine
    text = capsys.readouterr().out
    assert "numba speed-up (lambdify / numba): rhs" in text and "wrote" in text


def test_warm_start_in_a_fresh_process():
    seconds = bench.start_time("numba", quiet=True)
    assert 0 < seconds < 60


@pytest.mark.parametrize("argv, message", [
    (["--backends", "nope"], "unknown backend"),
    (["--backends", "numba,numba"], "twice"),
    (["--calls", "0"], "--calls"),
    (["--t-end", "-1"], "--t-end"),
    (["--json", "/nonexistent-folder/x.json"], "does not exist"),
])
def test_bad_input_is_a_usage_error(argv, message, capsys):
    assert main(["bench", *argv]) == 2
    assert message in capsys.readouterr().err


def test_table_lists_every_backend():
    data = {"machine": {"cpu": "x", "cores": 2, "load_average_at_start": None, "python": "3",
                        "numba": "0"},
            "backends": {"a": {"rhs_us": 1.0, "run_s": 2.0, "n_steps": 3, "n_rhs": 20,
                               "us_per_step": 4.0, "cold_start_s": None, "warm_start_s": 1.5}},
            "ratios": {}}
    table = bench.format_table(data)
    assert table.splitlines()[2].split() == ["a", "1.00", "2.000", "3", "20", "4.0", "-", "1.50",
                                             "-"]
