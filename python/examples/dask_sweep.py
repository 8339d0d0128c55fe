"""A `flexloop sweep` on a Dask cluster: the grid as a list of independent
points, one task per point, and points.csv in the columns (and the text)
`flexloop sweep` writes.

    # on one machine, a local cluster of N worker processes:
    python dask_sweep.py --mass 0.3:1.7:29 --stiffness 0.5:1.5:21 --workers 2 --out points.csv
    # on a real cluster (docs/python.md): the wheel installed on every
    # machine, `dask scheduler` on one and `dask worker tcp://HOST:8786` on each
    python dask_sweep.py --scheduler tcp://HOST:8786 --out points.csv

The points need no shared filesystem: each task gets the base scenario (a
case name or a dict) and three numbers, and returns one row.
"""

import argparse
import pathlib
import sys
from typing import Any, Union

import flexloop
from dask.distributed import Client, LocalCluster, wait


def run_sweep(
    client: Client,
    scenario: Union[str, dict[str, Any]] = "paper-case3",
    mass: str = "0.3:1.7:29",
    stiffness: str = "0.5:1.5:21",
    compensator: str = "both",
    timeout: float = None,
) -> list[dict[str, Any]]:
    """Every point of `flexloop sweep --mass M --stiffness S --compensator
    C` around `scenario`, one task each on `client`'s workers; the results
    in the grid's order. Raises if a point fails or `timeout` (s) passes."""
    points = flexloop.sweep_grid(mass, stiffness, compensator)
    masses, stiffnesses, switches = zip(*points)
    futures = client.map(
        flexloop.sweep_point,
        [scenario] * len(points),
        masses,
        stiffnesses,
        switches,
        # Two points never share a key: the grid holds each once.
        key=[f"flexloop-point-{m!r}-{s!r}-{c}" for m, s, c in points],
        pure=False,
    )
    wait(futures, timeout=timeout)
    return client.gather(futures)


def write_csv(path: pathlib.Path, results: list[dict[str, Any]]) -> None:
    """points.csv: the header and one line per result, as `flexloop sweep`
    writes them."""
    path.write_text(flexloop.sweep_csv(results))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", default="paper-case3", help="the base case (default paper-case3), or a TOML file")
    p.add_argument("--mass", default="0.3:1.7:29", help="mass scales, LO:HI:N or one value")
    p.add_argument("--stiffness", default="0.5:1.5:21", help="stiffness scales, LO:HI:N or one value")
    p.add_argument("--compensator", default="both", choices=["on", "off", "both"])
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", help="a running scheduler's address, e.g. tcp://HOST:8786")
    where.add_argument("--workers", type=int, default=2, help="worker processes of a local cluster on loopback (default 2)")
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("points.csv"))
    args = p.parse_args()
    try:
        # Checked here, before any task is sent: bad ranges are one line.
        n = len(flexloop.sweep_grid(args.mass, args.stiffness, args.compensator))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.scheduler:
        client = Client(args.scheduler)
        cluster = None
    else:
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    try:
        print(f"{n} points on {len(client.scheduler_info()['workers'])} workers ({client.scheduler.address})")
        results = run_sweep(client, args.case, args.mass, args.stiffness, args.compensator)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    write_csv(args.out, results)
    diverged = sum(r["diverged"] for r in results)
    disagree = sum(r["analysis_positive"] == r["diverged"] for r in results)
    print(f"written: {args.out} ({len(results)} points, {diverged} diverged, analysis and simulation disagree at {disagree})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
