"""``acn sweep --executor dask``: a quick sweep on a real Dask ``LocalCluster`` (two worker
processes on this machine) writes the same CSV as the local process pool."""

import csv
import sys

import pytest

from acn_mw.commands import main

NO_EXTRA = "the cluster extra is not installed: pip install 'acn_mw[cluster]' (the test extra includes it)"


def rows_without_wall_time(path):
    """The CSV's rows, less wall_seconds: the one column that is not a function of the seed."""
    with path.open() as f:
        return [{k: v for k, v in row.items() if k != "wall_seconds"} for row in csv.DictReader(f)]


@pytest.mark.slow
@pytest.mark.multiprocess
def test_a_sweep_on_a_local_cluster_writes_the_pools_csv(tmp_path, capsys):
    distributed = pytest.importorskip("distributed", reason=NO_EXTRA)
    assert main(["sweep", "perceiver-loss", "--quick", "--out", str(tmp_path / "pool")]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  host="127.0.0.1") as cluster:
        assert main(["sweep", "perceiver-loss", "--quick", "--out", str(tmp_path / "dask"), "--executor", "dask",
                     "--scheduler", cluster.scheduler_address]) == 0
        with distributed.Client(cluster.scheduler_address) as client:
            executed = client.run(lambda dask_worker: dask_worker.state.executed_count)
    assert "2 Dask workers" in capsys.readouterr().err
    pool = rows_without_wall_time(tmp_path / "pool" / "perceiver-loss.csv")
    on_cluster = rows_without_wall_time(tmp_path / "dask" / "perceiver-loss.csv")
    # The quick sweep's eight runs (four loss rates, both profiles), one a row, went to the cluster's workers.
    assert len(pool) == 8 and on_cluster == pool
    assert sum(executed.values()) == len(pool), executed


def test_dask_without_a_scheduler_is_refused(tmp_path, capsys):
    assert main(["sweep", "perceiver-loss", "--quick", "--out", str(tmp_path), "--executor", "dask"]) == 2
    assert "--scheduler" in capsys.readouterr().err
    assert main(["sweep", "perceiver-loss", "--quick", "--out", str(tmp_path), "--executor", "dask",
                 "--scheduler", "not an address"]) == 2
    assert "'not an address'" in capsys.readouterr().err
    assert main(["sweep", "perceiver-loss", "--quick", "--out", str(tmp_path),
                 "--scheduler", "tcp://127.0.0.1:8786"]) == 2
    assert "--executor dask" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())


def test_without_the_extra_the_dask_executor_says_what_to_install(tmp_path, capsys, monkeypatch):
    # A None entry in sys.modules makes `import distributed` raise ImportError, as when it is absent.
    monkeypatch.setitem(sys.modules, "distributed", None)
    assert main(["sweep", "perceiver-loss", "--quick", "--out", str(tmp_path), "--executor", "dask",
                 "--scheduler", "tcp://127.0.0.1:8786"]) == 1
    assert capsys.readouterr().err == "acn sweep: the Dask executor needs the cluster extra: pip install 'acn_mw[cluster]'\n"


@pytest.mark.slow
def test_a_scheduler_that_does_not_answer_is_one_line(tmp_path, capsys):
    pytest.importorskip("distributed", reason=NO_EXTRA)
    from acn_mw.layer1_comm.zenoh_io.session import free_tcp_port

    argv = ["sweep", "perceiver-loss", "--quick", "--out", str(tmp_path), "--executor", "dask",
            "--scheduler", f"tcp://127.0.0.1:{free_tcp_port()}"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("acn sweep: no Dask scheduler answers at") and err.count("\n") == 1
