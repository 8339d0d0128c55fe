"""Wall time of flexloop.simulate(CASE) against `flexloop sim --case CASE
--no-plots` for the same run, interleaved (CLI, Python, CLI, Python, ...)
so that both see the same load (docs/performance.md, "Python simulate").

    python time_vs_cli.py path/to/release/flexloop [CASE] [ROUNDS]
"""

import statistics
import subprocess
import sys
import tempfile
import time

import flexloop


def main() -> int:
    binary = sys.argv[1]
    case = sys.argv[2] if len(sys.argv) > 2 else "paper-case3"
    rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 20
    cli, py = [], []
    with tempfile.TemporaryDirectory() as out:
        cmd = [binary, "sim", "--case", case, "--no-plots", "--out", out]
        subprocess.run(cmd, check=True, capture_output=True)  # warm the page cache
        flexloop.simulate(case)
        for _ in range(rounds):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            cli.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            flexloop.simulate(case)
            py.append(time.perf_counter() - t0)
    for name, ts in (("CLI (process, incl. trajectory.csv)", cli), ("Python simulate()", py)):
        print(f"{name}: median {statistics.median(ts) * 1e3:.1f} ms, min {min(ts) * 1e3:.1f} ms, max {max(ts) * 1e3:.1f} ms ({rounds} runs)")
    print(f"Python / CLI: median {statistics.median(py) / statistics.median(cli):.3f}, min {min(py) / min(cli):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
