"""Kinematics throughput on this machine: prints figures, asserts nothing.

    python benchmarks/bench_kinematics.py [--poses 1000000] [--path-samples 100000]

* batched inverse kinematics (rod lengths only, and the full IK with all
  twelve hinge angles) over random poses of the paper's workspace box;
* forward kinematics (Newton, paper eq. 7-8) cold-started from the home pose;
* forward kinematics warm-started along a dense curved path (the way the
  trajectory verification uses it), with the iteration statistics.
Targets (issue 2): IK >= 1,000,000 poses/s; FK >= 20,000 poses/s with a
median <= 5 Newton iterations along a path.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from planning.pose import matrix_from_euler_deg
from planning.robot import (
    default_geometry,
    forward_kinematics,
    forward_kinematics_path,
    inverse_kinematics,
    rod_lengths_mm,
)


def _best_of(fn, repeat: int = 3) -> float:  # type: ignore[no-untyped-def]
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return float(best)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=1_000_000)
    parser.add_argument("--fk-poses", type=int, default=50_000)
    parser.add_argument("--path-samples", type=int, default=100_000)
    args = parser.parse_args()
    geometry = default_geometry()
    rng = np.random.default_rng(2026)
    low, high = np.array([-35.0, -35.0, 540.0]), np.array([45.0, 45.0, 620.0])
    pos = rng.uniform(low, high, (args.poses, 3))
    rot = matrix_from_euler_deg(rng.uniform(-15.0, 15.0, (args.poses, 3)))

    t = _best_of(lambda: rod_lengths_mm(geometry, pos, rot))
    print(
        f"IK rod lengths      : {args.poses / t:14,.0f} poses/s  ({args.poses:,} poses, {t:.3f} s)"
    )
    t = _best_of(lambda: inverse_kinematics(geometry, pos, rot))
    print(
        f"IK full (12 hinges) : {args.poses / t:14,.0f} poses/s  ({args.poses:,} poses, {t:.3f} s)"
    )

    n = args.fk_poses
    lengths = rod_lengths_mm(geometry, pos[:n], rot[:n])
    fk = forward_kinematics(geometry, lengths, [0.0, 0.0, 600.0])
    t = _best_of(lambda: forward_kinematics(geometry, lengths, [0.0, 0.0, 600.0]))
    err = np.max(np.abs(fk.position_mm - pos[:n]))
    print(
        f"FK cold (home guess): {n / t:14,.0f} poses/s, median {np.median(fk.iterations):.0f} "
        f"iterations, max {fk.iterations.max()}, converged {fk.converged.mean():.1%}, "
        f"max position error {err:.1e} mm"
    )

    m = args.path_samples
    s = np.linspace(0.0, 1.0, m)
    path = np.stack(
        [10 - 10 * s + 12 * np.sin(np.pi * s), 10 - 10 * s - 9 * np.sin(np.pi * s), 560 + 40 * s],
        axis=1,
    )
    eul = np.stack([12 * (1 - s), 15 * (1 - s) ** 2, 10 * np.cos(np.pi * s / 2)], axis=1)
    prot = matrix_from_euler_deg(eul)
    plen = rod_lengths_mm(geometry, path, prot)
    fkp = forward_kinematics_path(geometry, plen, path[0], prot[0])
    t = _best_of(lambda: forward_kinematics_path(geometry, plen, path[0], prot[0]))
    err = np.max(np.abs(fkp.position_mm - path))
    print(
        f"FK along a path     : {m / t:14,.0f} poses/s, median {np.median(fkp.iterations):.0f} "
        f"iterations, mean {fkp.iterations.mean():.2f}, max {fkp.iterations.max()}, "
        f"converged {fkp.converged.mean():.1%}, max position error {err:.1e} mm"
    )


if __name__ == "__main__":
    main()
