"""Executors for parameter sweeps: serial, a process pool, a Dask cluster (book section 9.5)."""
import concurrent.futures as cf
import operator

import numpy as np
import pytest

from scooter.analysis.sweeps import SerialExecutor, get_executor, parameter_sweep, run_tasks

SPEEDS = np.array([3.0, 5.0, 7.0])


def _fail(x):
    raise ArithmeticError(f"task {x} failed")


@pytest.fixture(scope="module")
def serial_sweep():
    return parameter_sweep("mB", [80.0, 90.0], SPEEDS, model="benchmark-bicycle", progress=False)


def test_serial_runs_in_order_with_progress(capsys):
    assert run_tasks(operator.mul, [(2, 3), (4, 5), (6, 7)]) == [6, 20, 42]
    err = capsys.readouterr().err
    assert "[sweep] 3/3 done" in err


def test_errors_reach_the_caller():
    with pytest.raises(ArithmeticError, match="task [12] failed"):
        run_tasks(_fail, [1, 2], progress=False)
    with pytest.raises(ValueError, match="unknown executor 'threads'"):
        get_executor("threads")
    with pytest.raises(TypeError):
        get_executor(3.0)


def test_serial_executor_is_an_executor():
    ex = SerialExecutor()
    assert isinstance(ex, cf.Executor)
    assert ex.submit(pow, 2, 10).result() == 1024
    assert list(ex.map(abs, [-1, -2])) == [1, 2]


def test_sweep_result(serial_sweep):
    r = serial_sweep
    assert r.eigenvalues.shape == (2, 3, 4)
    assert r.modes == ("weave", "weave", "capsize", "castering")
    assert r.max_real().shape == (2, 3)
    # the benchmark's own mass reproduces its weave speed inside the range
    for crit in r.critical:
        assert crit["weave"] and 3 < crit["weave"][0] < 5


def test_process_pool_agrees_with_serial(serial_sweep):
    r = parameter_sweep("mB", [80.0, 90.0], SPEEDS, model="benchmark-bicycle",
                        executor="processes", workers=2, progress=False)
    np.testing.assert_allclose(r.eigenvalues, serial_sweep.eigenvalues, rtol=1e-12, atol=1e-12)


def test_dask_local_cluster_agrees_with_serial(serial_sweep, capsys):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        assert run_tasks(operator.add, [(1, 2), (3, 4)], client) == [3, 7]
        r = parameter_sweep("mB", [80.0, 90.0], SPEEDS, model="benchmark-bicycle",
                            executor=client)
    np.testing.assert_allclose(r.eigenvalues, serial_sweep.eigenvalues, rtol=1e-12, atol=1e-12)
    assert "[sweep mB] 2/2 done" in capsys.readouterr().err
