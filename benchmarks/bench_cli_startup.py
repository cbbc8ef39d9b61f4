"""Start-up time of the command line on this machine: prints figures, asserts nothing.

    python benchmarks/bench_cli_startup.py [--runs 10]

Times ``hexaplan --help`` (and, for comparison, ``plan --help`` and a bare
``python -c pass``) as fresh processes; median and best wall time. Target
(issue 8): ``hexaplan --help`` under 0.3 s.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

CASES = {
    "python -c pass": [sys.executable, "-c", "pass"],
    "hexaplan --help": [sys.executable, "-m", "app.cli", "--help"],
    "hexaplan plan --help": [sys.executable, "-m", "app.cli", "plan", "--help"],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    args = parser.parse_args()
    for label, cmd in CASES.items():
        times = []
        for _ in range(max(1, args.runs)):
            t0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True)
            times.append(time.perf_counter() - t0)
        print(
            f"{label:<24} median {statistics.median(times):.3f} s, best {min(times):.3f} s "
            f"({len(times)} runs)"
        )


if __name__ == "__main__":
    main()
