"""python/examples/dask_sweep.py on a Dask LocalCluster of two worker
processes on loopback: the same numbers, and the same points.csv lines, as
`flexloop sweep` of the same grid."""

import importlib.util
import os

import flexloop
from conftest import GRID, REPO, SHORT_CASE3, parse_points_csv
from dask.distributed import Client, LocalCluster

spec = importlib.util.spec_from_file_location("dask_sweep", REPO / "python/examples/dask_sweep.py")
dask_sweep = importlib.util.module_from_spec(spec)
spec.loader.exec_module(dask_sweep)


def test_a_dask_sweep_equals_flexloop_sweep(cli_sweep, tmp_path):
    text, _ = cli_sweep
    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        scheduler_port=0,
        dashboard_address=None,
        worker_dashboard_address=None,
    ) as cluster, Client(cluster, timeout=120) as client:
        client.wait_for_workers(2, timeout=120)
        workers = client.scheduler_info()["workers"]
        assert all(a.startswith("tcp://127.0.0.1:") for a in workers), workers
        # Worker processes, not this one's threads.
        pids = set(client.run(os.getpid).values())
        assert len(pids) == 2 and os.getpid() not in pids
        results = dask_sweep.run_sweep(client, SHORT_CASE3, *GRID, timeout=300)
    points = flexloop.sweep_grid(*GRID)
    assert [(r["mass_scale"], r["stiffness_scale"], r["compensator"]) for r in results] == points
    expected = parse_points_csv(text)
    for r in results:
        assert r == expected[(r["mass_scale"], r["stiffness_scale"], r["compensator"])]
    out = tmp_path / "points.csv"
    dask_sweep.write_csv(out, results)
    ours, theirs = out.read_text().splitlines(), text.splitlines()
    assert ours[0] == theirs[0]
    assert sorted(ours[1:]) == sorted(theirs[1:])
