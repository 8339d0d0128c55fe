"""Shared helpers: the real `flexloop` binary, run as the CLI user runs it."""

import csv
import io
import os
import pathlib
import subprocess

import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def flexloop_bin() -> pathlib.Path:
    """The CLI to compare with: $FLEXLOOP_BIN (.ci/python sets it), else the
    workspace's release build."""
    path = pathlib.Path(os.environ.get("FLEXLOOP_BIN", REPO / "target/release/flexloop"))
    if not path.is_file():
        pytest.fail(f"no flexloop binary at {path}: run `cargo build --release --bin flexloop` or set FLEXLOOP_BIN")
    return path


@pytest.fixture
def cli(flexloop_bin, tmp_path):
    """Runs `flexloop ARGS...` in a scratch directory; returns the
    CompletedProcess (text output)."""

    def run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
        return subprocess.run(
            [str(flexloop_bin), *args],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    return run


def cli_error(proc: subprocess.CompletedProcess) -> str:
    """The CLI's one-line message for bad input, without `error: `."""
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("error: "), proc.stderr
    return lines[0][len("error: ") :]


def read_trajectory_csv(path: pathlib.Path) -> dict[str, np.ndarray]:
    """trajectory.csv grouped as simulate() groups it ("q1".."q3" -> "q"),
    every value parsed with float() (correctly rounded, so the shortest
    round-trip text the CLI writes gives back its exact bits)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    columns = {name: [float(r[i]) for r in body] for i, name in enumerate(header)}
    groups: dict[str, list[list[float]]] = {}
    for name, values in columns.items():
        # tip_x, tip_y, tip_z -> tip; q1, q2, q3 -> q; t_s, stage stay.
        base = name[:-2] if name[-2:] in ("_x", "_y", "_z") else name.rstrip("0123456789")
        groups.setdefault(base, []).append(values)
    single = ("t_s", "stage", "plant_mode")
    return {b: np.array(c[0] if b in single else c, dtype=np.float64).T for b, c in groups.items()}


def assert_bits_equal(a: np.ndarray, b: np.ndarray, what: str) -> None:
    """Exact equality of float64 bit patterns (0.0 and -0.0 differ)."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    assert a.shape == b.shape, (what, a.shape, b.shape)
    same = a.view(np.uint64) == b.view(np.uint64)
    if not same.all():
        i = np.argwhere(~same)[0]
        raise AssertionError(f"{what}: first difference at {tuple(i)}: {a[tuple(i)]!r} != {b[tuple(i)]!r} ({(~same).sum()} differ)")


# Paper case 3 (NE = 2, 1 kHz), 0.4 s instead of 3 s: quick points.
SHORT_CASE3 = (REPO / "scenarios/paper-case3.toml").read_text().replace("duration_s = 3.0", "duration_s = 0.4")
assert "duration_s = 0.4" in SHORT_CASE3
GRID = ("0.3:0.75:2", "1:1.25:2", "both")


def parse_points_csv(text: str) -> dict[tuple, dict]:
    """points.csv's rows by (mass, stiffness, compensator), typed as
    sweep_point() returns them (floats parsed exactly)."""
    rows = {}
    for r in csv.DictReader(io.StringIO(text)):
        typed = {}
        for k, v in r.items():
            if v in ("true", "false"):
                typed[k] = v == "true"
            elif v == "":
                typed[k] = None
            else:
                typed[k] = float(v)
        rows[(typed["mass_scale"], typed["stiffness_scale"], typed["compensator"])] = typed
    return rows


@pytest.fixture(scope="session")
def cli_sweep(flexloop_bin, tmp_path_factory):
    """`flexloop sweep` of GRID around SHORT_CASE3: (points.csv text, the
    base's path)."""
    d = tmp_path_factory.mktemp("sweep")
    base = d / "short-case3.toml"
    base.write_text(SHORT_CASE3)
    mass, stiffness, comp = GRID
    proc = subprocess.run(
        [str(flexloop_bin), "sweep", "--scenario", str(base), "--mass", mass, "--stiffness", stiffness, "--compensator", comp, "--out", str(d / "out"), "--jobs", "2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return (d / "out" / "points.csv").read_text(), base
