"""Recompute the independent optimum (or certified bracket) of every suite scenario.

    python benchmarks/suite/compute_optima.py            # recompute, compare with the files
    python benchmarks/suite/compute_optima.py --write    # and store the figures in them

A scenario file is ``{"case": <case JSON, app/schemas/case.py>, "suite": {...}}``;
``suite.method`` says how the optimum is obtained (see :mod:`optima`), and this
script fills ``lower_mm``, ``upper_mm``, ``optimum_mm`` (``null`` for a bracket),
``exact``, ``numeric_mm`` (the elastic-band cross-check) and ``how``. Nothing here
runs a planner. Exit status 1 when a stored figure differs from the recomputed one
by more than 1e-6 mm.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from optima import (  # noqa: E402
    coupled_path_valid,
    polyline_length_mm,
    polyline_optimum,
    pose_path_valid,
    rim_lower_bound_mm,
    safe_polygon,
    sphere_detour,
)

from app.schemas.case import validate_case  # noqa: E402
from app.services.cases import problem_from_case  # noqa: E402
from planning.pose import Pose  # noqa: E402
from planning.scene import PlanningProblem  # noqa: E402

EPS_MM = 2e-3
"""Growth of the binding obstacle for the upper-bound witness path (and its piece length)."""

PIECES = 200
"""Each witness motion of the 6-DOF bracket is checked as this many pieces."""


def _balls(problem: PlanningProblem) -> list[tuple[np.ndarray, float]]:
    return [(s.center_mm, s.radius_mm) for s in problem.scene.spheres]


def _detour_bounds(
    problem: PlanningProblem, centre: np.ndarray, radius: float
) -> tuple[float, float]:
    s, g = problem.start.position_mm, problem.goal.position_mm
    lower = sphere_detour(s, g, centre, radius).length_mm
    witness = safe_polygon(s, g, centre, radius, EPS_MM)
    if not coupled_path_valid(problem, witness):
        raise RuntimeError("the witness path is not valid: the relaxation is not tight here")
    return lower, polyline_length_mm(witness)


def _numeric(
    problem: PlanningProblem,
    balls: list[tuple[np.ndarray, float]],
    discs: list[tuple[np.ndarray, float]],
) -> float:
    s, g = problem.start.position_mm, problem.goal.position_mm
    axis = g - s
    side = np.cross(axis, [0.0, 0.0, 1.0])
    if np.linalg.norm(side) < 1e-9:
        side = np.cross(axis, [1.0, 0.0, 0.0])
    side = side / np.linalg.norm(side)
    up = np.cross(axis / np.linalg.norm(axis), side)
    best = np.inf
    for bulge in (side, -side, up, -up):
        opt = polyline_optimum(s, g, balls, discs, side_mm=15.0 * bulge)
        if opt.min_clearance_mm >= 0.0:
            best = min(best, opt.length_mm)
    return float(best)


def sphere_method(problem: PlanningProblem, suite: dict[str, Any]) -> dict[str, Any]:
    k = int(suite["sphere"])
    ball = problem.scene.spheres[k]
    lower, upper = _detour_bounds(problem, ball.center_mm, ball.radius_mm)
    return {
        "lower_mm": lower,
        "upper_mm": upper,
        "optimum_mm": lower,
        "exact": True,
        "numeric_mm": _numeric(problem, _balls(problem), []),
        "how": (
            f"closed form around sphere {k} (tangent + great-circle arc + tangent in the plane "
            "of start, goal and centre) is a lower bound (the other constraints relaxed); the "
            f"same path around the sphere grown by {EPS_MM:g} mm passes the scene's motion "
            "validator with every obstacle and the kinematics (coupled orientation): upper bound"
        ),
    }


def disc_method(problem: PlanningProblem, suite: dict[str, Any]) -> dict[str, Any]:
    sc = problem.scene
    s, g = problem.start.position_mm, problem.goal.position_mm
    z0 = float(s[2])
    if abs(g[2] - z0) > 1e-9:
        raise ValueError("disc method needs the start and goal at one height")
    lo, hi = float(sc.workspace.low_mm[2]), float(sc.workspace.high_mm[2])
    if suite["disc"] == "bone":
        bone = sc.bone
        assert bone is not None
        if not (bone.z_min_mm <= lo and hi <= bone.z_max_mm):
            raise ValueError("the bone must span the workspace's z range")
        axis, radius = np.asarray(bone.center_xy_mm), bone.radius_mm
        what = "the bone cylinder"
    else:
        frag = sc.fragment
        assert frag is not None
        ball = sc.spheres[int(suite["sphere"])]
        ez = np.array([0.0, 0.0, 1.0])
        for pose in (problem.start, problem.goal):
            if not np.allclose(pose.rotation @ ez, ez, atol=1e-12):
                raise ValueError("fragment_sphere needs the fragment axis vertical at both ends")
        cz = float(ball.center_mm[2])
        if not (cz <= lo and hi <= cz + frag.length_mm):
            raise ValueError("the sphere's height must lie along the fragment axis everywhere")
        axis, radius = ball.center_mm[:2], ball.radius_mm + frag.radius_mm
        what = (
            f"sphere {suite['sphere']} grown by the fragment radius (the keep-out of a vertical "
            "fragment whose axis spans the sphere's height)"
        )
    centre = np.array([axis[0], axis[1], z0])
    lower, upper = _detour_bounds(problem, centre, radius)
    return {
        "lower_mm": lower,
        "upper_mm": upper,
        "optimum_mm": lower,
        "exact": True,
        "numeric_mm": _numeric(problem, [], [(np.asarray(axis, float), radius)]),
        "how": (
            f"{what} spans the workspace's z range, so projecting onto z = {z0:g} mm shortens a "
            "path and keeps it clear: the 2-D tangent + arc + tangent around the disc is a lower "
            f"bound; that path around the disc grown by {EPS_MM:g} mm passes the scene's motion "
            "validator (coupled orientation, kinematics): upper bound"
        ),
    }


def rim_method(problem: PlanningProblem, suite: dict[str, Any]) -> dict[str, Any]:
    bone = problem.scene.bone
    assert bone is not None
    s_pose, g_pose = problem.start, problem.goal
    s, g = s_pose.position_mm, g_pose.position_mm
    lower = rim_lower_bound_mm(s, g, np.asarray(bone.center_xy_mm), bone.radius_mm, bone.z_min_mm)

    def poses(x: np.ndarray) -> list[Pose]:
        a = np.array([x[0], s[1], x[1]])
        b = np.array([x[2], g[1], x[3]])
        return [s_pose, Pose(a, s_pose.rotation), Pose(b, g_pose.rotation), g_pose]

    def cost(x: np.ndarray) -> float:
        ps = poses(x)
        length = polyline_length_mm(np.stack([p.position_mm for p in ps]))
        return length if pose_path_valid(problem, ps, PIECES) else length + 1e3

    x0 = np.array(suite.get("witness_x0", [s[0], bone.z_min_mm - 10.0, g[0] + 10.0, g[2] - 5.0]))
    res = minimize(
        cost, x0, method="Nelder-Mead", options={"xatol": 1e-5, "fatol": 1e-6, "maxiter": 4000}
    )
    witness = poses(res.x)
    if not pose_path_valid(problem, witness, PIECES):
        raise RuntimeError("no valid witness path found for the upper bound")
    upper = polyline_length_mm(np.stack([p.position_mm for p in witness]))
    return {
        "lower_mm": lower,
        "upper_mm": upper,
        "optimum_mm": None,
        "exact": False,
        "numeric_mm": None,
        "witness": [
            {"position_mm": p.position_mm.tolist(), "euler_deg": p.euler_deg.tolist()}
            for p in witness
        ],
        "how": (
            "lower: the reference point may not enter the bone, so a path crosses the cylinder "
            "rho = r last at or below the end face: min over the rim circle of |s - q| + |q - g| "
            "(grid of 2^16 angles less its Lipschitz error); it relaxes the solid fragment and "
            "the rotation. upper: start -> pull out (start rotation) -> move while turning to "
            "the goal rotation -> dock, waypoints optimised by Nelder-Mead, every motion "
            "(linear position, slerp rotation) accepted by the scene's motion validator "
            f"(checked as {PIECES} pieces each)"
        ),
    }


METHODS = {"sphere": sphere_method, "disc": disc_method, "rim": rim_method}
FIGURES = ("lower_mm", "upper_mm", "optimum_mm", "numeric_mm")


def compute(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(file contents, recomputed suite figures)`` of one scenario file."""
    data = json.loads(path.read_text(encoding="utf-8"))
    problem = problem_from_case(validate_case(data["case"], reachability=False))
    suite = data["suite"]
    return data, METHODS[suite["method"]](problem, suite)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*", type=Path, help="scenario files (default: all here)")
    ap.add_argument("--write", action="store_true", help="store the figures in the files")
    args = ap.parse_args(argv)
    files = args.files or sorted(HERE.glob("*.json"))
    status = 0
    for path in files:
        data, fig = compute(path)
        old = data["suite"]
        drift = [
            k
            for k in FIGURES
            if fig.get(k) is not None
            and (old.get(k) is None or abs(float(old[k]) - float(fig[k])) > 1e-6)
        ]
        flag = "" if not drift else f"   CHANGED: {', '.join(drift)}"
        opt = "bracket" if fig["optimum_mm"] is None else f"optimum {fig['optimum_mm']:.6f}"
        num = "" if fig["numeric_mm"] is None else f", numeric {fig['numeric_mm']:.6f}"
        print(f"{path.stem:<18} [{fig['lower_mm']:.6f}, {fig['upper_mm']:.6f}] {opt}{num}{flag}")
        if args.write:
            data["suite"] = {**old, **fig}
            path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        elif drift:
            status = 1
    return status


if __name__ == "__main__":
    raise SystemExit(main())
