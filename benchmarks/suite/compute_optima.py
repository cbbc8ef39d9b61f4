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
    DockGates,
    DockPath,
    chart_of_poses,
    chart_path_certificate,
    chart_path_length_mm,
    chart_path_valid,
    chart_poses,
    configuration_length_mm,
    coupled_path_valid,
    gate_lower_bound,
    lean_gate_lower_bound,
    minkowski_lower_bound_mm,
    optimise_dock_path,
    polyline_length_mm,
    polyline_optimum,
    pose_path_valid,
    relax_axis_witness,
    resample_chart_path,
    rim_lower_bound_mm,
    safe_polygon,
    shortening_moves,
    sphere_detour,
    tilt_dock_optimum,
    tilt_witness_uz,
)

from app.schemas.case import validate_case  # noqa: E402
from app.services.cases import problem_from_case  # noqa: E402
from planning.pose import Pose  # noqa: E402
from planning.scene import PlanningProblem  # noqa: E402

CONTACT_TOLERANCE_MM = 1e-6
"""The validity's contact tolerance (``make_validators``' default, used by ``bench``)."""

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


def _weight(problem: PlanningProblem, suite: dict[str, Any]) -> float:
    """The chart weight ``r`` of the configuration metric: the planners use the fragment
    radius (``CommonConfig.rotation_metric_mm_per_rad`` None); the file must agree."""
    frag = problem.scene.fragment
    assert frag is not None
    r = float(suite["rotation_weight_mm_per_rad"])
    if abs(r - frag.radius_mm) > 1e-12:
        raise ValueError(f"rotation_weight_mm_per_rad {r} must equal the fragment radius")
    return r


def _rotvec(rot: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return np.asarray(Rotation.from_matrix(rot).as_rotvec(), dtype=float)


def _rotation(rotvec: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return np.asarray(Rotation.from_rotvec(rotvec).as_matrix(), dtype=float)


WITNESS_PIECES = 200
"""Each motion of the relaxed 6-DOF witness is checked as this many pieces."""


def _pose_list(poses: list[Pose]) -> list[dict[str, list[float]]]:
    return [
        {"position_mm": p.position_mm.tolist(), "euler_deg": p.euler_deg.tolist()} for p in poses
    ]


def _dock_witness(
    problem: PlanningProblem, suite: dict[str, Any], r: float
) -> tuple[list[Pose], float, float]:
    """The docking witness (pull out, turn, dock): ``(poses, configuration length,
    translational length)``, every motion accepted by the scene's motion validator."""
    bone = problem.scene.bone
    assert bone is not None
    s_pose, g_pose = problem.start, problem.goal
    s, g = s_pose.position_mm, g_pose.position_mm

    def poses(x: np.ndarray) -> list[Pose]:
        a = np.array([x[0], s[1], x[1]])
        b = np.array([x[2], g[1], x[3]])
        return [s_pose, Pose(a, s_pose.rotation), Pose(b, g_pose.rotation), g_pose]

    def cost(x: np.ndarray) -> float:
        ps = poses(x)
        length = configuration_length_mm(ps, r)
        return length if pose_path_valid(problem, ps, PIECES) else length + 1e3

    x0 = np.array(suite.get("witness_x0", [s[0], bone.z_min_mm - 10.0, g[0] + 10.0, g[2] - 5.0]))
    res = minimize(
        cost, x0, method="Nelder-Mead", options={"xatol": 1e-5, "fatol": 1e-6, "maxiter": 4000}
    )
    coarse = poses(res.x)
    if not pose_path_valid(problem, coarse, PIECES):
        raise RuntimeError("no valid witness path found for the upper bound")
    # then pulled taut (positions and the fraction of the start-goal rotation)
    lam0 = np.array([0.0, 0.0, 1.0, 1.0])
    pos, lam = relax_axis_witness(problem, np.stack([p.position_mm for p in coarse]), lam0, r)
    witness = (
        [s_pose]
        + [
            Pose(p, s_pose.rotation @ _rotation(f * _rotvec(s_pose.rotation.T @ g_pose.rotation)))
            for p, f in zip(pos[1:-1], lam[1:-1], strict=True)
        ]
        + [g_pose]
    )
    if not pose_path_valid(problem, witness, WITNESS_PIECES):
        raise RuntimeError("the relaxed witness path is not valid")
    trans = polyline_length_mm(np.stack([p.position_mm for p in witness]))
    return witness, configuration_length_mm(witness, r), trans


def _rim_mm(problem: PlanningProblem) -> float:
    bone = problem.scene.bone
    assert bone is not None
    s, g = problem.start.position_mm, problem.goal.position_mm
    return rim_lower_bound_mm(s, g, np.asarray(bone.center_xy_mm), bone.radius_mm, bone.z_min_mm)


_WITNESS_HOW = (
    "upper: start -> pull out (start rotation) -> move while turning to the goal rotation -> "
    "dock, waypoints optimised by Nelder-Mead in the configuration metric, then pulled taut "
    "(densified to 1, 0.5, 0.25 mm, red-black midpoint relaxation; every rotation on the "
    "start-goal geodesic, so slerp = the chart's straight line), every motion accepted by the "
    f"scene's motion validator (checked as {WITNESS_PIECES} pieces each)"
)


def rim_method(problem: PlanningProblem, suite: dict[str, Any]) -> dict[str, Any]:
    r = _weight(problem, suite)
    s_pose, g_pose = problem.start, problem.goal
    rim = _rim_mm(problem)
    turn_mm = r * float(np.linalg.norm(_rotvec(s_pose.rotation.T @ g_pose.rotation)))
    lower = minkowski_lower_bound_mm(rim, turn_mm)
    witness, upper, trans = _dock_witness(problem, suite, r)
    return {
        "metric": "configuration",
        "lower_mm": lower,
        "upper_mm": upper,
        "optimum_mm": None,
        "exact": False,
        "numeric_mm": None,
        "translational_lower_mm": rim,
        "translational_upper_mm": trans,
        "witness": _pose_list(witness),
        "how": (
            "configuration metric sqrt(|dp|^2 + r^2 |dv|^2) (r the fragment radius, the "
            "planners' cost in orientation plan). lower: sqrt(L_p^2 + (r theta)^2) "
            "(Minkowski), L_p the translational rim bound (the reference point may not enter "
            "the bone, so a path crosses the cylinder rho = r last at or below the end face: "
            "min over the rim circle of |s - q| + |q - g|, grid of 2^16 angles less its "
            "Lipschitz error), theta the start-goal rotation angle; it relaxes the solid "
            "fragment. " + _WITNESS_HOW
        ),
    }


GATE_GAP_MM = 2e-3
"""Branch-and-bound gap of the ``gate`` lower bound (the bound is at most this below the
relaxed problem's minimum)."""


def dock_gates(problem: PlanningProblem, suite: dict[str, Any]) -> DockGates:
    """The ``gate`` relaxation's data of a docking scenario (checks its assumptions)."""
    sc = problem.scene
    bone, frag = sc.bone, sc.fragment
    assert bone is not None and frag is not None
    _weight(problem, suite)  # the chart weight must be the fragment radius
    s_pose, g_pose = problem.start, problem.goal
    axis = np.asarray(bone.center_xy_mm, float)
    if not np.allclose(g_pose.position_mm, [axis[0], axis[1], bone.z_min_mm], atol=1e-12):
        raise ValueError("gate: the goal must be the centre of the bone's lower end face")
    if not np.allclose(g_pose.rotation, np.eye(3), atol=1e-12):
        raise ValueError("gate: the goal rotation must be the identity (coaxial)")
    if not sc.workspace.high_mm[2] + frag.radius_mm < bone.z_max_mm:
        raise ValueError("gate: the workspace must keep the top face below the bone's far end")
    s = s_pose.position_mm
    n = s_pose.rotation @ np.array([0.0, 0.0, 1.0])
    lean = float(np.arctan2(n[1], n[0]) - np.arctan2(s[1] - axis[1], s[0] - axis[0]))
    return DockGates(
        rho_a_mm=float(np.linalg.norm(s[:2] - axis)),
        z_a_mm=float(s[2] - bone.z_min_mm),
        dist_ab_mm=float(np.linalg.norm(g_pose.position_mm - s)),
        tilt_a_rad=float(np.arccos(np.clip(n[2], -1.0, 1.0))),
        theta_rad=float(np.linalg.norm(_rotvec(s_pose.rotation.T @ g_pose.rotation))),
        r_mm=frag.radius_mm,
        bone_r_mm=bone.radius_mm,
        tol_mm=CONTACT_TOLERANCE_MM,
        lean_a_rad=float(np.angle(np.exp(1j * lean))),
    )


GATE_LEAN_GAP_MM = 0.1
"""Branch-and-bound gap of the ``gate`` bound with gate 1's lean (4-D search, slower)."""


def gate_lower_figures(gates: DockGates, upper: float) -> dict[str, Any]:
    """The ``gate`` method's lower-bound figures (both searches), given the upper bound."""
    gb = gate_lower_bound(gates, upper, gap_mm=GATE_GAP_MM)
    lb = lean_gate_lower_bound(gates, upper, gap_mm=GATE_LEAN_GAP_MM)
    return {
        "metric": "configuration",
        "lower_mm": max(gb.lower_mm, lb.lower_mm),
        "optimum_mm": None,
        "exact": False,
        "numeric_mm": None,
        "gate_lower_mm": gb.lower_mm,
        "gate_value_mm": gb.value_mm,
        "gate_tilts_deg": [float(np.rad2deg(gb.tilt1_rad)), float(np.rad2deg(gb.tilt2_rad))],
        "gate_point": [float(v) for v in gb.point],
        "gate_cells": gb.cells,
        "lean_gate_lower_mm": lb.lower_mm,
        "lean_gate_value_mm": lb.value_mm,
        "lean_gate_complete": lb.complete,
        "lean_gate_cell_deg": [float(np.rad2deg(v)) for v in lb.cell[:3]],
        "lean_gate_point": [float(v) for v in lb.point],
        "lean_gate_cells": lb.cells,
    }


def _gate_how() -> str:
    return (
        "configuration metric sqrt(|dp|^2 + r^2 |dv|^2) (r the fragment radius, the "
        "planners' cost in orientation plan). lower (gates, README): beside the bone the "
        "top face (a disc of radius r, tilt t, lean at angle gamma from the direction to "
        "the bone axis) has slope tan psi = tan t cos gamma towards the axis and reaches "
        "r cos psi, so a valid pose with rho < R_b + r cos psi - tau has z <= tau + tan psi "
        "max(0, rho - R_b + tau) (psi >= 0; tau the contact tolerance; attained by a face "
        "leaning towards the bone, pivoting on its edge); a motion therefore passes gate 1 "
        "(rho = R_b + r cos psi - tau, z <= tau + r sin psi) and then gate 2 (rho = R_b - "
        "2 tau, z <= tau); each of its three pieces is at least sqrt(d^2 + r^2 a^2) long "
        "(Minkowski), d the distance of its ends, a the angle it turns, bounded by the "
        "axis directions (1-Lipschitz) and the start-goal angle theta; the minimum over "
        "gate 1's tilt, lean and azimuth by branch and bound, each cell a convex program "
        "certified by its linearisation's minimum over the polytope (gap "
        f"{GATE_LEAN_GAP_MM:g} mm; without the lean, over both gates' tilts, gap "
        f"{GATE_GAP_MM:g} mm: gate_lower_mm); tilts above a cap make a path longer than "
        "the upper bound. upper: the best known path (best_known_how), every motion "
        "accepted by the scene's validator"
    )


DOCK_EDGES = 30
"""Motions of each restart of the free 6-DOF optimisation (:func:`free_dock_witness`)."""
DOCK_MARGINS_MM = (0.05, 0.01, 0.002)
"""Continuation of the demanded fragment-bone clearance (each restart)."""
DOCK_REFINE = ((45, 0.002), (60, 0.002), (60, 5e-4))
"""The best restart refined: ``(motions, margin_mm)`` in turn."""
DOCK_TAIL_MM = 5e-3
"""Length of the final pure translation into face contact."""
DOCK_CERT_STEP_MM = 1.25e-4
"""Sample spacing (in ``x``) of the certificate's check of the best known path."""


def dock_starts(problem: PlanningProblem, r: float) -> dict[str, np.ndarray]:
    """Qualitatively different initial chart paths ``(M, 6)`` for the free 6-DOF optimisation.

    Way round the rim in the plane of start, goal and bone axis or on either side of it
    (``+y``, ``-y``), turning early or late, leaning towards the bone, twisting beyond the goal's
    rotation either way about the fragment axis; none needs to be valid.
    """
    x_s = chart_of_poses([problem.start], r)[0]
    x_g = chart_of_poses([problem.start, problem.goal], r)[1]
    w = x_g[3:]
    tz = r * np.array([0.0, 0.0, 0.3])  # 17 deg of twist about z
    lean_in = r * np.array([0.0, -0.35, 0.0])  # 20 deg about -y: leaning towards the bone

    def path(*via: tuple[float, float, float, np.ndarray]) -> np.ndarray:
        pts = [x_s] + [np.concatenate([[a, b, c], v]) for a, b, c, v in via] + [x_g]
        return np.stack(pts)

    z = float(problem.goal.position_mm[2])
    zero = np.zeros(3)
    return {
        "pull out, turn low, dock": path((23.0, 0.0, z - 1.0, zero), (11.2, 0.0, z - 4.0, w)),
        "diagonal below the face": path((11.5, 0.0, z - 3.0, 0.5 * w)),
        "round the +y side": path((20.0, 8.0, z - 2.0, w / 3), (8.0, 7.0, z - 2.0, 2 * w / 3)),
        "round the -y side": path((20.0, -8.0, z - 2.0, w / 3), (8.0, -7.0, z - 2.0, 2 * w / 3)),
        "turn early": path((23.0, 0.0, z + 5.0, w), (10.0, 0.0, z - 3.0, w)),
        "turn late": path((23.0, 0.0, z - 2.0, zero), (3.0, 0.0, z - 2.0, zero)),
        "lean towards the bone": path(
            (19.0, 0.0, z + 1.0, 0.5 * w + lean_in), (8.0, 0.0, z - 1.0, w)
        ),
        "twist +z": path((15.0, 0.0, z - 2.0, 0.5 * w + tz)),
        "twist -z": path((15.0, 0.0, z - 2.0, 0.5 * w - tz)),
    }


def _dock_continuation(
    problem: PlanningProblem, x0: np.ndarray, r: float, edges: int, margins: tuple[float, ...]
) -> list[tuple[float, DockPath, bool]]:
    """Optimise ``x0`` resampled to ``edges`` motions at each margin in turn (warm starts);
    ``(margin, path, valid)`` per step, valid by :func:`chart_path_valid`."""
    out = []
    x = resample_chart_path(x0, edges)
    for m in margins:
        res = optimise_dock_path(problem, x, r, m, DOCK_TAIL_MM)
        out.append((m, res, bool(chart_path_valid(problem, res.x, r).all())))
        x = res.x
    return out


def dock_path_checks(problem: PlanningProblem, x: np.ndarray, r: float) -> dict[str, Any]:
    """The checks of a best known docking path ``x`` (chart polyline): every motion valid
    in 0.005 mm pieces, the independent certificate on samples :data:`DOCK_CERT_STEP_MM`
    apart, 4000 random waypoint moves (seed 0) judged by the validator."""
    fine_ok = bool(chart_path_valid(problem, x, r, piece_mm=0.005).all())
    cert, cert_what, unproven = chart_path_certificate(problem, x, r, DOCK_CERT_STEP_MM)
    shorter = shortening_moves(problem, x, r, np.random.default_rng(0), trials=4000)
    return {
        "valid_pieces_0_005_mm": fine_ok,
        "certificate_worst_margin": cert,
        "certificate_worst": cert_what,
        "certificate_unproven_intervals": unproven,
        "certificate_step_mm": DOCK_CERT_STEP_MM,
        "shortening_trials": shorter.trials,
        "shortening_shorter": shorter.shorter,
        "shortening_valid": shorter.valid,
        "shortening_best_mm": shorter.best_mm,
    }


def free_dock_witness(problem: PlanningProblem, r: float, verbose: bool = True) -> dict[str, Any]:
    """The best known docking path: multi-start optimisation in the full pose space, checked.

    Each restart (:func:`dock_starts`) is optimised with :data:`DOCK_EDGES` motions
    through the margins :data:`DOCK_MARGINS_MM` (:func:`optima.optimise_dock_path`); the
    best valid one is refined (:data:`DOCK_REFINE`: more motions, a smaller margin).
    The best valid path is then checked: the validator on every motion in 0.02 and
    0.005 mm pieces, the independent certificate on samples :data:`DOCK_CERT_STEP_MM`
    apart, and 4000 random waypoint moves (:func:`optima.shortening_moves`). Returns
    the suite figures (``best_known_*``, ``upper_mm``, ``witness``).
    """
    import time

    t0 = time.perf_counter()
    restarts = []
    best: tuple[float, np.ndarray] | None = None
    for name, x0 in dock_starts(problem, r).items():
        steps = _dock_continuation(problem, x0, r, DOCK_EDGES, DOCK_MARGINS_MM)
        m, res, ok = steps[-1]
        restarts.append({"start": name, "length_mm": res.length_mm, "valid": ok})
        if verbose:
            print(
                f"  restart {name:<26} "
                + ", ".join(
                    f"m {mm:g}: {p.length_mm:.5f}{'' if v else ' INVALID'}" for mm, p, v in steps
                ),
                flush=True,
            )
        if ok and (best is None or res.length_mm < best[0]):
            best = (res.length_mm, res.x)
    if best is None:
        raise RuntimeError("free 6-DOF optimisation: no restart gave a valid path")
    refinement = [{"edges": DOCK_EDGES, "margin_mm": DOCK_MARGINS_MM[-1], "length_mm": best[0]}]
    x = best[1]
    final: DockPath | None = None
    for edges, m in DOCK_REFINE:
        ((_, res, ok),) = _dock_continuation(problem, x, r, edges, (m,))
        refinement.append({"edges": edges, "margin_mm": m, "length_mm": res.length_mm, "valid": ok})
        if verbose:
            print(
                f"  refine {edges} motions, margin {m:g}: {res.length_mm:.6f} valid {ok}",
                flush=True,
            )
        if not ok:
            break
        x, final = res.x, res
    if final is None:
        raise RuntimeError("free 6-DOF optimisation: no refinement gave a valid path")
    length = chart_path_length_mm(x)
    valid_lengths = [q["length_mm"] for q in restarts if q["valid"]]
    poses = chart_poses(problem, x, r)
    poses[0], poses[-1] = problem.start, problem.goal
    checks = {
        "edges": int(x.shape[0] - 1),
        "margin_mm": final.margin_mm,
        "tail_mm": DOCK_TAIL_MM,
        "min_sampled_clearance_mm": final.min_sampled_clearance_mm,
        **dock_path_checks(problem, x, r),
        "restarts": restarts,
        "restart_spread_mm": [min(valid_lengths), max(valid_lengths)],
        "refinement": refinement,
        "time_s": time.perf_counter() - t0,
    }
    return {
        "upper_mm": length,
        "best_known_mm": length,
        "best_known_checks": checks,
        "witness": _pose_list(poses),
        "witness_motion": "chart",
        "translational_upper_mm": polyline_length_mm(x[:, :3]),
    }


def _stored_dock_witness(
    problem: PlanningProblem, suite: dict[str, Any], r: float
) -> dict[str, Any]:
    """The stored best known path re-checked: every chart motion valid (0.02 mm pieces),
    its configuration and translational lengths recomputed."""
    poses = [Pose.from_euler_deg(p["position_mm"], p["euler_deg"]) for p in suite["witness"]]
    x = chart_of_poses(poses, r)
    if not chart_path_valid(problem, x, r).all():
        raise RuntimeError("the stored best known path is not valid")
    length = chart_path_length_mm(x)
    return {
        "upper_mm": length,
        "best_known_mm": length,
        "translational_upper_mm": polyline_length_mm(x[:, :3]),
    }


BEST_KNOWN_HOW = (
    "an upper bound found by optimisation, not certified optimal: the configuration length "
    "of the shortest valid path found in the full pose space (rotation free). A chart "
    "polyline (the planners' motions: straight in x = [p, r rotvec(R_start^T R)]) with the "
    "start, the goal and a final pure translation into contact fixed; its waypoints "
    "minimise the configuration length by SLSQP under the exact fragment-bone distance "
    ">= a margin at samples of every motion (semi-infinite exchange until a 64-point grid "
    "of every motion keeps half the margin), from 9 qualitatively different starts (round "
    "the rim in the plane or on either side, turning early or late, leaning towards the "
    "bone, twisting either way), margins 0.05, 0.01, 0.002 mm, the best refined to more "
    "motions and a smaller margin. Judged only by the scene's validator (every motion in "
    "0.02 and 0.005 mm pieces) and checked by the independent certificate (dense samples), "
    "local optimality by random waypoint moves (best_known_checks)"
)


def gate_method(
    problem: PlanningProblem, suite: dict[str, Any], optimise: bool = False
) -> dict[str, Any]:
    """Docking beside the bone: the gate bounds (:func:`optima.gate_lower_bound`, and
    with gate 1's lean :func:`optima.lean_gate_lower_bound`); the larger is stored. The
    upper bound is the best known path: the stored one re-checked, or with ``optimise``
    (or none stored) found afresh by :func:`free_dock_witness`."""
    r = _weight(problem, suite)
    if optimise or suite.get("witness_motion") != "chart":
        upper = free_dock_witness(problem, r)
    else:
        upper = _stored_dock_witness(problem, suite, r)
    return {
        **gate_lower_figures(dock_gates(problem, suite), upper["upper_mm"]),
        **upper,
        "translational_lower_mm": _rim_mm(problem),
        "best_known_how": BEST_KNOWN_HOW,
        "how": _gate_how(),
    }


TILT_EPS_MM = 1e-2
"""Offset of the ``tilt`` witness below the relaxed obstacle."""
TILT_PIECE_MM = 2e-3
"""Longest piece of the ``tilt`` witness."""


def tilt_method(problem: PlanningProblem, suite: dict[str, Any]) -> dict[str, Any]:
    """Exact optimum of a tilted fragment docking coaxially onto the bone's end face.

    Argument (also in the README). Let ``r`` be the fragment radius (= the chart
    weight), ``t`` the tilt of the fragment axis from the bone axis (vertical), ``z``
    the reference point's height above the bone's lower face. The top face is a disc
    of radius ``r`` about the reference point; its highest point lies ``r sin t`` above
    it, horizontally ``r cos t <= r`` from it. The workspace keeps the reference point
    within ``w`` (its xy half-width, the box centred on the bone axis) of the axis, with
    ``sqrt(2) w + r < R_bone``, and below ``z_max - r``: so that point is inside the
    open bone whenever ``z + r sin t > 0``. Every valid pose therefore has
    ``z <= f(u) = -r sin(u / r)``, ``u = r t``. Along a motion ``|dz| <= |dp|`` and
    ``r |dt| <= r |omega| <= r |dv|`` (the chart's exponential Jacobian has norm <= 1),
    so the curve ``(u, z)`` is no longer than the motion in the configuration metric.
    A curve reaching ``t = pi / 2`` is longer than ``r (pi - t_start)``, more than the
    optimum below (checked). Otherwise it lies in ``D = {0 <= u <= pi r / 2, z <= f(u)}``,
    where ``f`` is convex: with ``C`` the convex hull of ``A`` (the start) and the
    epigraph ``K`` of ``f``, after its last point ``Q`` in ``C`` outside ``int K`` (on one
    of the two tangent segments from ``A``) the curve lies outside ``C``, and its
    nearest-point projection onto ``C`` (1-Lipschitz) runs along ``dC`` from ``Q`` to
    ``B``; with ``|A - Q|`` before ``Q`` and the triangle inequality the length is at least
    ``|A - T| + arc(T -> B)`` (:func:`optima.tilt_dock_optimum`). A path with the
    reference point on the axis turning about one horizontal axis realises the curve,
    so the bound is the optimum (an infimum: that path slides in contact); the witness
    runs ``eps`` below it and is checked by the scene's motion validator.
    """
    sc = problem.scene
    bone, frag = sc.bone, sc.fragment
    assert bone is not None and frag is not None
    r = _weight(problem, suite)
    s_pose, g_pose = problem.start, problem.goal
    axis = np.array([bone.center_xy_mm[0], bone.center_xy_mm[1]])
    lo, hi = sc.workspace.low_mm, sc.workspace.high_mm
    w = float(np.max(np.abs(np.concatenate([lo[:2] - axis, hi[:2] - axis]))))
    if not np.sqrt(2.0) * w + frag.radius_mm < bone.radius_mm:
        raise ValueError("tilt: the workspace must keep the top face's rim inside the bone disc")
    if not hi[2] + frag.radius_mm < bone.z_max_mm:
        raise ValueError("tilt: the workspace must keep the top face below the bone's far end")
    for name, pose in (("start", s_pose), ("goal", g_pose)):
        if not np.allclose(pose.position_mm[:2], axis, atol=1e-12):
            raise ValueError(f"tilt: the {name} must lie on the bone axis")
    if not np.allclose(g_pose.rotation, np.eye(3), atol=1e-12):
        raise ValueError("tilt: the goal rotation must be the identity (coaxial)")
    n = _rotvec(s_pose.rotation)
    tilt = float(np.linalg.norm(n))
    if tilt == 0.0 or abs(n[2]) > 1e-12:
        raise ValueError("tilt: the start must be tilted about one horizontal axis")
    n = n / tilt
    z_face = bone.z_min_mm
    u_a, z_a = r * tilt, float(s_pose.position_mm[2] - z_face)
    if abs(float(g_pose.position_mm[2]) - z_face) > 1e-12:
        raise ValueError("tilt: the goal must dock at the bone's end face")
    opt = tilt_dock_optimum(u_a, z_a, r)
    if not r * (np.pi - tilt) > opt.length_mm:
        raise ValueError("tilt: curves through t = pi/2 are not excluded by length")
    lower = opt.length_mm - 1e-9

    from scipy.spatial.transform import Rotation

    uz = tilt_witness_uz(u_a, z_a, r, TILT_EPS_MM, TILT_PIECE_MM)
    rot = Rotation.from_rotvec(np.outer(uz[:, 0] / r, n)).as_matrix()
    base = s_pose.position_mm
    witness = [
        Pose(np.array([base[0], base[1], z_face + z]), rm)
        for (_, z), rm in zip(uz, rot, strict=True)
    ]
    witness[0], witness[-1] = s_pose, g_pose
    if not pose_path_valid(problem, witness, 1):
        raise RuntimeError("tilt: the witness path is not valid")
    upper = configuration_length_mm(witness, r)
    straight = [s_pose, g_pose]
    return {
        "metric": "configuration",
        "lower_mm": lower,
        "upper_mm": upper,
        "optimum_mm": lower,
        "exact": True,
        "numeric_mm": None,
        "tangent_tilt_deg": float(np.rad2deg(opt.tangent_u_mm / r)),
        "straight_mm": configuration_length_mm(straight, r),
        "straight_valid": pose_path_valid(problem, straight, 200),
        "witness_vertices": len(witness),
        "how": (
            "configuration metric sqrt(|dp|^2 + r^2 |dv|^2), r the fragment radius. "
            "relaxation: the top face's highest rim point (r sin t above the reference "
            "point, inside the bone disc because the workspace keeps the point near the axis) "
            "may not enter the bone, so every valid pose has z <= -r sin(u / r), u = r t; "
            "projecting a motion onto (u, z) does not lengthen it; that region's complement is "
            "convex, so the shortest curve is the tangent from the start to the curve plus "
            "the curve (projection onto the convex hull of the start and the epigraph): "
            "exact optimum (an infimum, in sliding contact). witness: that curve lowered by "
            f"{TILT_EPS_MM:g} mm, pieces of {TILT_PIECE_MM:g} mm, turning about one horizontal "
            "axis (the chart's straight line), then a pure translation into contact, every "
            "motion accepted by the scene's motion validator"
        ),
    }


METHODS = {
    "sphere": sphere_method,
    "disc": disc_method,
    "rim": rim_method,
    "gate": gate_method,
    "tilt": tilt_method,
}
FIGURES = ("lower_mm", "upper_mm", "optimum_mm", "numeric_mm", "best_known_mm")
DROPPED = ("witness_x0",)
"""Keys a recomputation removes (the former geodesic witness' Nelder-Mead start)."""


def compute(path: Path, optimise: bool = False) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(file contents, recomputed suite figures)`` of one scenario file; ``optimise``
    runs the free 6-DOF optimisation of a ``gate`` scenario instead of re-checking its
    stored best known path."""
    data = json.loads(path.read_text(encoding="utf-8"))
    problem = problem_from_case(validate_case(data["case"], reachability=False))
    suite = data["suite"]
    if suite["method"] == "gate":
        return data, gate_method(problem, suite, optimise=optimise)
    return data, METHODS[suite["method"]](problem, suite)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="*", type=Path, help="scenario files (default: all here)")
    ap.add_argument("--write", action="store_true", help="store the figures in the files")
    ap.add_argument(
        "--optimise",
        action="store_true",
        help="re-run the free 6-DOF optimisation of gate scenarios (minutes) instead of "
        "re-checking the stored best known path",
    )
    args = ap.parse_args(argv)
    files = args.files or sorted(HERE.glob("*.json"))
    status = 0
    for path in files:
        data, fig = compute(path, optimise=args.optimise)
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
        if fig.get("best_known_mm") is not None:
            num += f", best known {fig['best_known_mm']:.6f}"
        print(f"{path.stem:<18} [{fig['lower_mm']:.6f}, {fig['upper_mm']:.6f}] {opt}{num}{flag}")
        if args.write:
            data["suite"] = {k: v for k, v in {**old, **fig}.items() if k not in DROPPED}
            path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        elif drift:
            status = 1
    return status


if __name__ == "__main__":
    raise SystemExit(main())
