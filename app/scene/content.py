"""What the 3D scene shows, read from a stored case and its finished plan (no viser here).

:class:`PlanContent` turns the case JSON and the plan JSON a plan job stores
(the keys of ``hexaplan plan --json``) into arrays in mm and rotation matrices:
the scene (spheres, bone, fragment, workspace), the paths, the planner's tree,
and two ways to play the motion back:

- :class:`TimedMotion`: the certified trajectory. The pose at ``t_s`` is the
  Newton forward kinematics (:func:`planning.robot.forward_kinematics`) of the
  rod lengths at ``t_s``: a cubic Hermite curve through the stored samples and
  their velocities (``trajectory.t_s``, ``rod_lengths_mm``, ``rod_velocities_mm_s``),
  warm-started at the stored FK pose of the nearest sample. At a sample time it
  is the stored ``fk_position_mm`` / ``fk_euler_deg`` (the motion the robot makes).
- :class:`PathMotion`: a plan without a trajectory, played along its waypoints
  by arc length (mm, untimed).
- :class:`FixatorMotion`: a fixator prescription, strut by strut: step ``k`` is
  the state after the ``k``-th single-strut move of the whole prescription, and
  a fraction between steps turns that one strut continuously (FK again).

Everything here is plain numpy; :mod:`app.scene.views` draws it.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from app.schemas.case import CaseSpec, validate_case
from app.services.cases import problem_from_case
from planning.pose import Pose, interpolate, matrix_from_euler_deg
from planning.robot import HexapodGeometry, forward_kinematics, inverse_kinematics
from planning.scene import PlanningProblem

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RobotState:
    """One pose of the platform and what the robot looks like there.

    Attributes
    ----------
    position_mm : (3,) float
        Platform origin (fragment reference point), base frame.
    rotation : (3, 3) float
        ``base_R_platform``.
    rod_lengths_mm : (6,) float
        Joint centre to joint centre (inverse kinematics of the pose).
    hinge_deg : (12,) float
        Base hinges 1-6, then platform hinges 1-6.
    """

    position_mm: FloatArray
    rotation: FloatArray
    rod_lengths_mm: FloatArray
    hinge_deg: FloatArray


def robot_state(geometry: HexapodGeometry, position_mm: Any, rotation: Any) -> RobotState:
    """:class:`RobotState` of one pose (inverse kinematics for the rods and hinges)."""
    p = np.asarray(position_mm, dtype=float).reshape(3)
    r = np.asarray(rotation, dtype=float).reshape(3, 3)
    ik = inverse_kinematics(geometry, p, r)
    return RobotState(p, r, ik.rod_lengths_mm[0], ik.hinge_deg[0])


class Motion(Protocol):
    """A playable motion: a parameter in ``[0, end]`` to a robot state."""

    @property
    def end(self) -> float: ...

    @property
    def unit(self) -> str: ...

    def state_at(self, x: float) -> RobotState: ...


def _fk_state(
    geometry: HexapodGeometry, lengths_mm: FloatArray, guess_p: FloatArray, guess_r: FloatArray
) -> RobotState:
    fk = forward_kinematics(geometry, lengths_mm, guess_p, guess_r)
    if not fk.all_converged:  # keep the guess: never show a pose that the rods do not give
        return robot_state(geometry, guess_p, guess_r)
    return robot_state(geometry, fk.position_mm[0], fk.rotation[0])


@dataclass(frozen=True)
class TimedMotion:
    """The stored timed trajectory (``trajectory`` block of a plan), in seconds.

    Attributes
    ----------
    t_s : (T,) float
    rod_lengths_mm, rod_velocities_mm_s : (T, 6) float
    fk_position_mm : (T, 3) float
    fk_rotation : (T, 3, 3) float
    usable : bool
        The trajectory passed the certificate.
    """

    geometry: HexapodGeometry
    t_s: FloatArray
    rod_lengths_mm: FloatArray
    rod_velocities_mm_s: FloatArray
    fk_position_mm: FloatArray
    fk_rotation: FloatArray
    usable: bool

    @property
    def end(self) -> float:
        return float(self.t_s[-1])

    @property
    def unit(self) -> str:
        return "s"

    @cached_property
    def _spline(self) -> CubicHermiteSpline:
        return CubicHermiteSpline(self.t_s, self.rod_lengths_mm, self.rod_velocities_mm_s)

    def lengths_at(self, t_s: float) -> FloatArray:
        """``(6,)`` rod lengths at ``t_s`` (clipped to the trajectory's span)."""
        t = float(np.clip(t_s, self.t_s[0], self.t_s[-1]))
        return np.asarray(self._spline(t), dtype=float)

    def state_at(self, x: float) -> RobotState:
        t = float(np.clip(x, self.t_s[0], self.t_s[-1]))
        k = int(np.clip(np.searchsorted(self.t_s, t), 0, len(self.t_s) - 1))
        if k > 0 and t - self.t_s[k - 1] < self.t_s[k] - t:
            k -= 1
        if abs(t - self.t_s[k]) <= 1e-12:  # a stored sample: the stored FK pose itself
            return robot_state(self.geometry, self.fk_position_mm[k], self.fk_rotation[k])
        return _fk_state(
            self.geometry, self.lengths_at(t), self.fk_position_mm[k], self.fk_rotation[k]
        )


@dataclass(frozen=True)
class PathMotion:
    """A path without a trajectory, played by arc length (mm of reference-point travel).

    Attributes
    ----------
    positions_mm : (N, 3) float
    rotations : (N, 3, 3) float
    """

    geometry: HexapodGeometry
    positions_mm: FloatArray
    rotations: FloatArray

    @cached_property
    def _s_mm(self) -> FloatArray:
        seg = np.linalg.norm(np.diff(self.positions_mm, axis=0), axis=1)
        return np.concatenate([[0.0], np.cumsum(seg)])

    @property
    def end(self) -> float:
        return float(self._s_mm[-1])

    @property
    def unit(self) -> str:
        return "mm"

    def state_at(self, x: float) -> RobotState:
        s = self._s_mm
        if len(s) == 1 or s[-1] <= 0.0:
            return robot_state(self.geometry, self.positions_mm[0], self.rotations[0])
        x = float(np.clip(x, 0.0, s[-1]))
        k = int(np.clip(np.searchsorted(s, x, side="right") - 1, 0, len(s) - 2))
        f = 0.0 if s[k + 1] <= s[k] else (x - s[k]) / (s[k + 1] - s[k])
        a = Pose(self.positions_mm[k], self.rotations[k])
        b = Pose(self.positions_mm[k + 1], self.rotations[k + 1])
        p, r = interpolate(a, b, [f])
        return robot_state(self.geometry, p[0], r[0])


@dataclass(frozen=True)
class FixatorStep:
    """One single-strut move of a fixator prescription (or the mounted state, ``strut=None``).

    Attributes
    ----------
    day, session : int
    order : str
        The session's strut order, e.g. ``"3-6-5-4-2-1"``.
    index_in_session : int
        0-based position of this move in the session's order.
    strut : int or None
        Strut turned, 1-6 (``None`` for the mounted state of day 0).
    lengths_before_mm, lengths_after_mm : (6,) float
        Strut readings before and after this move.
    position_mm : (3,) float
    rotation : (3, 3) float
        Pose after the move (forward kinematics of ``lengths_after_mm``).
    """

    day: int
    session: int
    order: str
    index_in_session: int
    strut: int | None
    lengths_before_mm: FloatArray
    lengths_after_mm: FloatArray
    position_mm: FloatArray
    rotation: FloatArray


@dataclass(frozen=True)
class FixatorMotion:
    """A fixator prescription played strut by strut: ``x`` in steps (moves), fractional.

    Step 0 is the mounted state; step ``k`` the state after the ``k``-th move;
    ``x = k - 1 + f`` turns strut ``steps[k].strut`` by the fraction ``f``.
    """

    geometry: HexapodGeometry
    steps: tuple[FixatorStep, ...]

    @property
    def end(self) -> float:
        return float(len(self.steps) - 1)

    @property
    def unit(self) -> str:
        return "moves"

    @property
    def days(self) -> tuple[int, ...]:
        return tuple(sorted({s.day for s in self.steps}))

    def step_of_day_end(self, day: int) -> int:
        """Index of the last step of ``day`` (or of the last day before it)."""
        idx = [i for i, s in enumerate(self.steps) if s.day <= day]
        return idx[-1] if idx else 0

    def step_at(self, x: float) -> tuple[int, float]:
        """``(k, f)``: the move in progress (``steps[k]``) and its fraction done."""
        x = float(np.clip(x, 0.0, self.end))
        k = int(np.ceil(x - 1e-9))
        if k == 0:
            return 0, 1.0
        return k, 1.0 - (k - x)

    def state_at(self, x: float) -> RobotState:
        k, f = self.step_at(x)
        step = self.steps[k]
        if f >= 1.0 - 1e-9 or k == 0:
            return robot_state(self.geometry, step.position_mm, step.rotation)
        before = self.steps[k - 1]
        lengths = step.lengths_before_mm + f * (step.lengths_after_mm - step.lengths_before_mm)
        return _fk_state(self.geometry, lengths, before.position_mm, before.rotation)


def fixator_motion(
    geometry: HexapodGeometry, rows: list[dict[str, Any]], start: Pose
) -> FixatorMotion | None:
    """The strut-by-strut steps of a prescription's ``rows`` (``None`` if there are none).

    Every step's pose is the forward kinematics of its strut readings, warm-started
    at the pose the row reports after its session (the start pose for day 0).
    """
    if not rows:
        return None
    mounted = np.asarray(rows[0].get("strut_lengths_mm") or rows[0]["readings_mm"], dtype=float)
    lengths = mounted.copy()
    moves: list[dict[str, Any]] = []  # FixatorStep fields except the pose
    guesses_p: list[FloatArray] = []
    guesses_r: list[FloatArray] = []
    for row in rows:
        guess_p = np.asarray(row.get("position_mm", start.position_mm), dtype=float)
        euler = row.get("euler_deg")
        guess_r = start.rotation if euler is None else matrix_from_euler_deg(euler)
        for i, move in enumerate(row.get("moves") or []):
            before = lengths.copy()
            lengths[int(move["strut"]) - 1] = float(move["reading_mm"])
            moves.append(
                {
                    "day": int(row["day"]),
                    "session": int(row.get("session", 0)),
                    "order": str(row.get("order", "")),
                    "index_in_session": i,
                    "strut": int(move["strut"]),
                    "lengths_before_mm": before,
                    "lengths_after_mm": lengths.copy(),
                }
            )
            guesses_p.append(guess_p)
            guesses_r.append(guess_r)
    steps = [FixatorStep(0, 0, "", 0, None, mounted, mounted, start.position_mm, start.rotation)]
    if moves:
        fk = forward_kinematics(
            geometry,
            np.stack([m["lengths_after_mm"] for m in moves]),
            np.stack(guesses_p),
            np.stack(guesses_r),
        )
        for j, m in enumerate(moves):
            steps.append(FixatorStep(**m, position_mm=fk.position_mm[j], rotation=fk.rotation[j]))
    return FixatorMotion(geometry, tuple(steps))


def _poses(block: dict[str, Any] | None) -> tuple[FloatArray, FloatArray]:
    """``(N, 3)`` positions and ``(N, 3, 3)`` rotations of a ``waypoints``-like block."""
    if not block or not block.get("position_mm"):
        return np.zeros((0, 3)), np.zeros((0, 3, 3))
    p = np.asarray(block["position_mm"], dtype=float).reshape(-1, 3)
    e = block.get("euler_deg")
    r = matrix_from_euler_deg(np.asarray(e, float)) if e else np.tile(np.eye(3), (len(p), 1, 1))
    return p, r.reshape(-1, 3, 3)


@dataclass(frozen=True)
class PlanContent:
    """A stored case and its finished plan, as the scene draws them.

    Attributes
    ----------
    case : CaseSpec
    problem : PlanningProblem
        The case's scene (real keep-out zones, no execution buffer), start, goal.
    plan : dict
        The plan JSON as stored.
    path_mm, raw_path_mm, smoothed_mm : (N, 3) float
        Returned (post-processed) waypoints, the planner's raw path, the smoothed
        B-spline sampled every 0.5 mm (empty when absent).
    edges_mm : (E, 2, 3) float
        The planner's tree or roadmap (empty without the ``edges`` option).
    motion : TimedMotion or PathMotion
    fixator : FixatorMotion or None
    """

    case: CaseSpec
    problem: PlanningProblem
    plan: dict[str, Any]
    path_mm: FloatArray
    raw_path_mm: FloatArray
    smoothed_mm: FloatArray
    edges_mm: FloatArray
    motion: TimedMotion | PathMotion
    fixator: FixatorMotion | None

    @property
    def geometry(self) -> HexapodGeometry:
        return self.problem.scene.geometry

    @property
    def certified(self) -> bool:
        cert = self.plan.get("certificate") or {}
        return bool(cert.get("passed"))


def plan_content(case_data: dict[str, Any], plan: dict[str, Any]) -> PlanContent:
    """Read a stored case (JSON) and its plan result (JSON) into :class:`PlanContent`."""
    case = validate_case(case_data, reachability=False)
    problem = problem_from_case(case)
    g = problem.scene.geometry
    path_p, path_r = _poses(plan.get("waypoints"))
    raw_p, _ = _poses((plan.get("raw") or {}).get("waypoints"))
    smooth_p, _ = _poses(plan.get("smoothed"))
    edges = np.asarray(plan.get("edges_mm") or np.zeros((0, 2, 3)), dtype=float).reshape(-1, 2, 3)
    motion: TimedMotion | PathMotion
    traj = plan.get("trajectory")
    if traj and traj.get("t_s") and len(traj["t_s"]) >= 2:
        motion = TimedMotion(
            geometry=g,
            t_s=np.asarray(traj["t_s"], dtype=float),
            rod_lengths_mm=np.asarray(traj["rod_lengths_mm"], dtype=float),
            rod_velocities_mm_s=np.asarray(traj["rod_velocities_mm_s"], dtype=float),
            fk_position_mm=np.asarray(traj["fk_position_mm"], dtype=float),
            fk_rotation=matrix_from_euler_deg(np.asarray(traj["fk_euler_deg"], dtype=float)),
            usable=bool(traj.get("usable")),
        )
    elif len(path_p) >= 1:
        motion = PathMotion(g, path_p, path_r)
    else:
        s = problem.start
        motion = PathMotion(g, s.position_mm[None, :], s.rotation[None, :, :])
    fixator = None
    sched = plan.get("schedule")
    if sched and sched.get("kind") == "fixator" and sched.get("rows"):
        fixator = fixator_motion(g, sched["rows"], problem.start)
    return PlanContent(
        case=case,
        problem=problem,
        plan=plan,
        path_mm=path_p,
        raw_path_mm=raw_p,
        smoothed_mm=smooth_p,
        edges_mm=edges,
        motion=motion,
        fixator=fixator,
    )
