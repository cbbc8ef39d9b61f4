"""Independent optima of the suite scenarios (closed forms, a checked numeric optimiser).

Nothing here calls a planner. The figures are in the planners' metric: the
translational length (mm) of the fragment reference point, the paper's metric.
Validity is the scene's one definition (:mod:`planning.validity`), used only to
*verify* a constructed path; the geometry of every optimum is computed here.

How each bound is obtained
--------------------------
``sphere``
    The shortest path from ``s`` to ``g`` outside one ball (radius ``r``, centre
    ``c``) is straight when the segment misses the ball, else tangent + great-circle
    arc + tangent in the plane through ``s``, ``g`` and ``c``:
    ``L = sqrt(|s-c|^2 - r^2) + sqrt(|g-c|^2 - r^2) + r (beta - acos(r/|s-c|) - acos(r/|g-c|))``,
    ``beta`` the angle s-c-g. Dropping every other constraint is a relaxation, so
    this is a **lower bound** of the scenario; the same path with the ball grown by
    ``eps`` (arc as a circumscribed polygon) is checked valid by the scene's motion
    validator against *all* obstacles, kinematics included, which makes its length
    an **upper bound**: the optimum is then exact to ``upper - lower`` (~1e-5 mm).
``disc``
    A vertical cylinder (the bone, or the solid fragment's keep-out: a sphere of
    radius ``r_s`` grown by the fragment radius ``r_f`` when the fragment axis stays
    vertical) that spans the workspace's whole z range, with ``s`` and ``g`` at one
    height ``z0``. Projecting any path onto the plane ``z = z0`` shortens it and keeps
    it outside the cylinder, so the optimum is the 2-D tangent + arc + tangent around
    the disc (the ``sphere`` formula with the centre in that plane); upper bound as
    above.
``rim``
    (6-DOF docking) The goal lies on the bone's lower end face, the start beside the
    bone above that face. The reference point may not enter the bone, so a path must
    cross the cylinder ``rho = r`` last at a height ``z <= z_min``: ``L >= min_phi
    |s - q(phi)| + |q(phi) - g|`` over the rim circle ``q(phi)``, minimised on a fine
    grid minus its Lipschitz error (``r * step``). A **lower bound** only (the solid
    fragment and the rotation add constraints it relaxes); the upper bound is a
    constructed pose path (pull out, turn in a clear region, dock) whose waypoints are
    optimised with scipy and whose every motion the validator accepts.

``gate``
    (6-DOF docking, the solid fragment) The top face beside the bone reaches
    ``r cos psi`` towards the bone axis with slope ``tan psi`` (``tan psi = tan t cos
    gamma``: tilt ``t``, lean at ``gamma`` from the direction to the axis), so a motion
    passes gate 1 (``rho = R_b + r cos psi - tau``, ``z <= tau + r sin psi``) and then gate
    2 (``rho = R_b - 2 tau``, ``z <= tau``); each of the three pieces is bounded by
    Minkowski's inequality with the angle it turns; branch and bound over the gates
    (:func:`gate_lower_bound` without the lean, :func:`lean_gate_lower_bound` with it),
    each cell a convex program with a certified linearisation bound. A **lower bound**
    (the README has the argument). The upper bound is the best known path: a chart
    polyline (rotation free) optimised under the exact fragment-bone distance
    (:func:`optimise_dock_path`, multi-start in ``compute_optima.py``), judged only by
    the validator (:func:`chart_path_valid`), checked by the independent certificate
    (:func:`chart_path_certificate`) and by random waypoint moves
    (:func:`shortening_moves`): an upper bound found by optimisation, not certified
    optimal (``best_known_mm``).

``polyline_optimum`` is the numeric cross-check: a dense polyline optimised by
SLSQP with every vertex outside the obstacles grown by a margin, then checked with
exact segment clearances; tests compare it with the closed forms (golden numbers).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from planning.planners.base import CommonConfig, Context
from planning.pose import Pose
from planning.scene import PlanningProblem
from planning.validity import make_validators, slerp_rotations

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Detour:
    """Shortest path around one ball (or disc) and its length.

    Attributes
    ----------
    length_mm : float
    points_mm : (N, 3) float
        The path, the arc sampled densely (for plots and checks).
    wraps : bool
        False when the straight segment already misses the ball.
    """

    length_mm: float
    points_mm: FloatArray
    wraps: bool


def segment_point_distance_mm(p0: FloatArray, p1: FloatArray, c: FloatArray) -> FloatArray:
    """``(M,)`` exact distance of segments ``p0 -> p1`` ``(M, 3)`` to point ``c`` ``(3,)``."""
    d = p1 - p0
    den = np.einsum("ij,ij->i", d, d)
    t = np.einsum("ij,ij->i", c - p0, d) / np.where(den > 0, den, 1.0)
    t = np.clip(t, 0.0, 1.0)
    return np.asarray(np.linalg.norm(p0 + t[:, None] * d - c, axis=1), dtype=float)


def sphere_detour(
    s_mm: FloatArray, g_mm: FloatArray, c_mm: FloatArray, r_mm: float, arc_points: int = 400
) -> Detour:
    """Shortest path from ``s`` to ``g`` outside the open ball ``|x - c| < r`` (closed form)."""
    s, g, c = (np.asarray(v, dtype=float) for v in (s_mm, g_mm, c_mm))
    if segment_point_distance_mm(s[None], g[None], c)[0] >= r_mm:
        return Detour(float(np.linalg.norm(g - s)), np.stack([s, g]), False)
    ds, dg = float(np.linalg.norm(s - c)), float(np.linalg.norm(g - c))
    if ds <= r_mm or dg <= r_mm:
        raise ValueError(f"start or goal inside the ball (|s-c| {ds}, |g-c| {dg}, r {r_mm})")
    e1 = (s - c) / ds
    w = (g - c) - ((g - c) @ e1) * e1
    if np.linalg.norm(w) < 1e-12:  # s, c, g collinear: any plane through the line
        w = np.cross(e1, [1.0, 0.0, 0.0])
        if np.linalg.norm(w) < 1e-6:
            w = np.cross(e1, [0.0, 1.0, 0.0])
    e2 = w / np.linalg.norm(w)
    beta = float(np.arccos(np.clip((g - c) @ (s - c) / (ds * dg), -1.0, 1.0)))
    a_s, a_g = float(np.arccos(r_mm / ds)), float(np.arccos(r_mm / dg))
    arc = beta - a_s - a_g
    length = np.sqrt(ds**2 - r_mm**2) + np.sqrt(dg**2 - r_mm**2) + r_mm * arc
    phi = np.linspace(a_s, beta - a_g, arc_points)
    ring = c + r_mm * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    return Detour(float(length), np.vstack([s, ring, g]), True)


def safe_polygon(
    s_mm: FloatArray, g_mm: FloatArray, c_mm: FloatArray, r_mm: float, eps_mm: float = 1e-3
) -> FloatArray:
    """``(N, 3)`` polyline strictly outside the ball: the detour around radius ``r + eps``,
    every segment (arc chords and tangent pieces) at most ``eps`` long.

    The chords' sagitta ``eps^2 / (8 r)`` keeps them beyond ``r + eps / 2``. Short
    segments matter for the solid model: the motion validator proves a sampled interval
    clear only when its end margins exceed how far the fragment can move in it, so a
    path that runs ``eps`` from an obstacle must be made of pieces of about ``eps``.
    Its length exceeds :func:`sphere_detour`'s by O(eps); it is the upper-bound witness.
    """
    big = r_mm + eps_mm
    d = sphere_detour(s_mm, g_mm, c_mm, big, arc_points=3)
    if not d.wraps:
        pieces = [d.points_mm]
    else:
        a, t_s, t_g, b = d.points_mm[0], d.points_mm[1], d.points_mm[-2], d.points_mm[-1]
        arc = d.length_mm - float(np.linalg.norm(t_s - a) + np.linalg.norm(b - t_g))
        fine = sphere_detour(s_mm, g_mm, c_mm, big, arc_points=int(np.ceil(arc / eps_mm)) + 1)
        pieces = [np.stack([a, t_s]), fine.points_mm[1:-1], np.stack([t_g, b])]
    out = []
    for piece in pieces:
        for p, q in itertools.pairwise(piece):
            k = max(int(np.ceil(np.linalg.norm(q - p) / eps_mm)), 1)
            out.append(p + np.linspace(0.0, 1.0, k + 1)[:-1, None] * (q - p))
    out.append(pieces[-1][-1:])
    return np.vstack(out)


def rim_lower_bound_mm(
    s_mm: FloatArray, g_mm: FloatArray, axis_xy_mm: FloatArray, r_mm: float, z_face_mm: float
) -> float:
    """Lower bound ``min_phi |s - q| + |q - g|`` over the rim circle at ``z_face_mm``.

    See the module docstring (``rim``). The minimum over a grid of ``2^16`` angles,
    less the Lipschitz error ``r * step`` of the function between grid points.
    """
    s, g = np.asarray(s_mm, float), np.asarray(g_mm, float)
    n = 1 << 16
    phi = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    q = np.stack(
        [
            axis_xy_mm[0] + r_mm * np.cos(phi),
            axis_xy_mm[1] + r_mm * np.sin(phi),
            np.full(n, z_face_mm),
        ],
        axis=1,
    )
    f = np.linalg.norm(q - s, axis=1) + np.linalg.norm(q - g, axis=1)
    return float(f.min() - 2.0 * r_mm * (2.0 * np.pi / n))


def subdivided(points_mm: FloatArray, step_mm: float) -> FloatArray:
    """The same polyline with every segment cut into pieces at most ``step_mm`` long."""
    p = np.asarray(points_mm, dtype=float)
    out = []
    for a, b in itertools.pairwise(p):
        k = max(int(np.ceil(np.linalg.norm(b - a) / step_mm)), 1)
        out.append(a + np.linspace(0.0, 1.0, k + 1)[:-1, None] * (b - a))
    out.append(p[-1:])
    return np.vstack(out)


def coupled_path_valid(
    problem: PlanningProblem, points_mm: FloatArray, step_mm: float | None = None
) -> bool:
    """Whether the polyline is valid with the paper's coupled orientation (every motion).

    ``step_mm`` cuts the segments first (the same path, checked more finely: the motion
    validator's interval test needs margins of about the piece length).
    """
    ctx = Context(problem, CommonConfig())
    p = np.asarray(points_mm, dtype=float)
    if step_mm is not None:
        p = subdivided(p, step_mm)
    lam = ctx.progress(p)
    lam[0], lam[-1] = 0.0, 1.0
    ok = ctx.states_valid(p[1:-1]) if len(p) > 2 else np.ones(0, bool)
    moves = ctx.motions_valid(p[:-1], lam[:-1], p[1:], lam[1:])
    return bool(np.all(ok) and np.all(moves))


def pose_path_valid(problem: PlanningProblem, poses: list[Pose], pieces: int = 1) -> bool:
    """Whether every motion (linear position, slerp rotation) between the poses is valid.

    ``pieces`` cuts each motion into that many (the same motion, checked more finely).
    """
    mv = make_validators(problem.scene)
    p = np.stack([q.position_mm for q in poses])
    r = np.stack([q.rotation for q in poses])
    f = np.linspace(0.0, 1.0, pieces + 1)
    m = p.shape[0] - 1
    owner = np.repeat(np.arange(m), pieces + 1)
    frac = np.tile(f, m)
    pos = p[:-1][owner] + frac[:, None] * (p[1:] - p[:-1])[owner]
    rot = slerp_rotations(r[:-1], r[1:], frac, owner)
    pos, rot = pos.reshape(m, pieces + 1, 3), rot.reshape(m, pieces + 1, 3, 3)
    a_p, b_p = pos[:, :-1].reshape(-1, 3), pos[:, 1:].reshape(-1, 3)
    a_r, b_r = rot[:, :-1].reshape(-1, 3, 3), rot[:, 1:].reshape(-1, 3, 3)
    return bool(np.all(mv.check_motions(a_p, a_r, b_p, b_r)))


def polyline_length_mm(points_mm: FloatArray) -> float:
    return float(np.linalg.norm(np.diff(np.asarray(points_mm, float), axis=0), axis=1).sum())


@dataclass(frozen=True)
class NumericOptimum:
    """A dense polyline optimised under vertex constraints, then checked exactly.

    Attributes
    ----------
    length_mm : float
    points_mm : (N, 3) float
    min_clearance_mm : float
        Exact smallest segment clearance to the obstacles (>= 0: the polyline is clear).
    """

    length_mm: float
    points_mm: FloatArray
    min_clearance_mm: float


def polyline_optimum(
    s_mm: FloatArray,
    g_mm: FloatArray,
    balls: list[tuple[FloatArray, float]],
    discs: list[tuple[FloatArray, float]] | None = None,
    side_mm: FloatArray | None = None,
    vertices: int = 128,
    margin_mm: float = 0.01,
    sweeps: int = 2000,
) -> NumericOptimum:
    """Pull a polyline from ``s`` to ``g`` taut around the obstacles (an elastic band).

    Each sweep moves every inner vertex to the midpoint of its neighbours (the
    gradient step of the squared-length energy, whose minimisers are evenly spaced
    shortest paths), then projects it out of every obstacle grown by ``margin_mm``.
    Coarse to fine (8, 16, ... ``vertices`` points). The result is checked with exact
    segment clearances, so ``length_mm`` with ``min_clearance_mm >= 0`` is the length
    of a path that is clear: an upper bound of the point-model optimum, and, being a
    converged local optimum, a cross-check of the closed forms.

    Parameters
    ----------
    balls : list of (centre (3,), radius)
        Keep-out balls.
    discs : list of (axis xy (2,), radius)
        Keep-out vertical cylinders (unbounded in z).
    side_mm : (3,) float, optional
        Initial bulge of the polyline (picks the homotopy class).
    """
    s, g = np.asarray(s_mm, float), np.asarray(g_mm, float)
    bulge = np.zeros(3) if side_mm is None else np.asarray(side_mm, float)
    centres = np.array([np.asarray(c, float) for c, _ in balls]).reshape(-1, 3)
    radii = np.array([float(r) for _, r in balls]) + margin_mm
    axes = np.array([np.asarray(a, float) for a, _ in discs or []]).reshape(-1, 2)
    dradii = np.array([float(r) for _, r in discs or []]) + margin_mm

    def project(p: FloatArray) -> FloatArray:
        for _ in range(3):
            for c, r in zip(centres, radii, strict=True):
                v = p - c
                d = np.linalg.norm(v, axis=1)
                inside = d < r
                p[inside] = c + v[inside] * (r / np.maximum(d[inside], 1e-12))[:, None]
            for a, r in zip(axes, dradii, strict=True):
                v = p[:, :2] - a
                d = np.linalg.norm(v, axis=1)
                inside = d < r
                p[inside, :2] = a + v[inside] * (r / np.maximum(d[inside], 1e-12))[:, None]
        return p

    n = 8
    t = np.linspace(0.0, 1.0, n)
    pts = s + t[:, None] * (g - s) + np.sin(np.pi * t)[:, None] * bulge
    while True:
        pts[1:-1] = project(pts[1:-1])
        for _ in range(sweeps):
            pts[1:-1] = project(0.5 * (pts[:-2] + pts[2:]))
        if n >= vertices:
            break
        mid = 0.5 * (pts[:-1] + pts[1:])
        fine = np.empty((2 * n - 1, 3))
        fine[0::2], fine[1::2] = pts, mid
        pts, n = fine, 2 * n - 1
    clear = np.inf
    for c, r in balls:
        dist = segment_point_distance_mm(pts[:-1], pts[1:], np.asarray(c, float))
        clear = min(clear, float(dist.min() - r))
    for a, r in discs or []:
        lift = np.array([a[0], a[1], 0.0])
        flat = pts * np.array([1.0, 1.0, 0.0])
        clear = min(clear, float(segment_point_distance_mm(flat[:-1], flat[1:], lift).min() - r))
    return NumericOptimum(polyline_length_mm(pts), pts, clear)


def configuration_length_mm(poses: list[Pose], weight_mm_per_rad: float) -> float:
    """Length of a pose polyline in the planners' orientation-"plan" metric.

    ``x = [p, r rotvec(R_0^T R)]`` (``R_0`` the first pose's rotation, ``r`` =
    ``weight_mm_per_rad``), summed Euclidean edge lengths ``sqrt(|dp|^2 + r^2 |dv|^2)``.
    This is the length of the motion the planners make between the poses (straight
    in ``x``); it equals the slerp motion :func:`pose_path_valid` checks whenever each
    edge turns about one fixed axis through ``R_0`` (e.g. the edges of the witnesses
    here, which turn from ``v = 0`` or keep ``v`` fixed, or turn about one axis).
    """
    from scipy.spatial.transform import Rotation

    r0 = poses[0].rotation
    p = np.stack([q.position_mm for q in poses])
    v = np.stack([Rotation.from_matrix(r0.T @ q.rotation).as_rotvec() for q in poses])
    x = np.concatenate([p, weight_mm_per_rad * v], axis=1)
    return float(np.linalg.norm(np.diff(x, axis=0), axis=1).sum())


def minkowski_lower_bound_mm(translational_lower_mm: float, rotation_lower_mm: float) -> float:
    """``sqrt(L_p^2 + L_v^2)``: a lower bound of ``int sqrt(|p'|^2 + r^2 |v'|^2)`` ds.

    Minkowski's integral inequality: the integral of the norm of ``(|p'|, r |v'|)`` is at
    least the norm of its integrals ``(int |p'|, int r |v'|)``, and each integral is at
    least its own lower bound (``L_p`` the translational one; ``L_v = r |v_goal|``, the
    chart distance of the rotation part, straight lines being the chart's shortest).
    """
    return float(np.hypot(translational_lower_mm, rotation_lower_mm))


@dataclass(frozen=True)
class TiltDock:
    """The exact optimum of the ``tilt`` scenario in the plane ``(u, z)``.

    ``u = r t`` (``t`` the fragment axis' tilt, ``r`` the fragment radius = the chart
    weight), ``z`` the reference point's height relative to the bone's end face; the
    relaxed obstacle is ``z > f(u) = -r sin(u / r)``. The start ``A = (u_a, z_a)`` lies
    below the curve, the goal ``B = (0, 0)`` on it.

    Attributes
    ----------
    length_mm : float
        ``|A - T| + arc(T -> B)``: the tangent from ``A`` to the curve, then the curve.
    tangent_u_mm : float
        ``u`` of the tangent point ``T`` (0 when the segment ``A -> B`` misses the obstacle:
        then the optimum is that segment).
    """

    length_mm: float
    tangent_u_mm: float


def tilt_curve_mm(u_mm: FloatArray, r_mm: float) -> FloatArray:
    """``f(u) = -r sin(u / r)``: the highest rim point of a top face tilted ``u / r`` rad
    lies ``r sin(u / r)`` above the reference point."""
    return np.asarray(-r_mm * np.sin(np.asarray(u_mm, float) / r_mm), dtype=float)


def tilt_arc_mm(u_mm: float, r_mm: float) -> float:
    """Arc length of ``f`` from ``u = 0`` to ``u_mm`` (adaptive quadrature, ~1e-13 mm)."""
    from scipy.integrate import quad

    val, _ = quad(lambda w: np.sqrt(1.0 + np.cos(w / r_mm) ** 2), 0.0, u_mm, epsabs=1e-14)
    return float(val)


def tilt_dock_optimum(u_a_mm: float, z_a_mm: float, r_mm: float) -> TiltDock:
    """Shortest path from ``A = (u_a, z_a)`` (``z_a <= f(u_a)``) to ``(0, 0)`` in
    ``{z <= f(u)}``, ``0 <= u_a < pi r / 2`` (see :class:`TiltDock`, the proof in the
    README and :func:`compute_optima.tilt_method`).

    ``f`` is convex on ``[0, pi r / 2]`` (``f'' = sin(u / r) / r >= 0``), so the taut
    string from ``A`` is a tangent segment to ``T`` and then the curve; ``T`` solves
    ``f(u) - z_a = f'(u) (u - u_a)``, whose left side minus right side is increasing in
    ``u`` on ``[0, u_a]`` (derivative ``f''(u) (u_a - u) >= 0``): a unique root, by
    bisection to 1e-15 mm; the length is stationary in ``u`` at ``T``, so that error
    enters squared.
    """
    from scipy.optimize import brentq

    if not (0.0 <= u_a_mm < 0.5 * np.pi * r_mm):
        raise ValueError(f"u_a = {u_a_mm} mm must lie in [0, pi r / 2) = [0, {np.pi * r_mm / 2})")
    f0 = float(tilt_curve_mm(np.array(u_a_mm), r_mm))
    if z_a_mm > f0 + 1e-12:
        raise ValueError(f"start z {z_a_mm} mm lies above the curve f(u_a) = {f0} mm")

    def gap(u: float) -> float:
        f = float(tilt_curve_mm(np.array(u), r_mm))
        return f - z_a_mm + np.cos(u / r_mm) * (u - u_a_mm)

    if gap(0.0) >= 0.0:  # the segment A -> B stays below the curve: straight
        return TiltDock(float(np.hypot(u_a_mm, z_a_mm)), 0.0)
    u_t = float(brentq(gap, 0.0, u_a_mm, xtol=1e-15))
    z_t = float(tilt_curve_mm(np.array(u_t), r_mm))
    length = float(np.hypot(u_a_mm - u_t, z_a_mm - z_t)) + tilt_arc_mm(u_t, r_mm)
    return TiltDock(length, u_t)


def tilt_witness_uz(
    u_a_mm: float, z_a_mm: float, r_mm: float, eps_mm: float = 1e-2, piece_mm: float = 2e-3
) -> FloatArray:
    """``(N, 2)`` polyline ``(u, z)`` strictly inside ``{z < f(u)}`` from ``A`` to
    ``(0, -eps)``, then ``(0, 0)``: the tangent to the curve lowered by ``eps``, chords of
    that curve ``eps`` long (sagitta ``<= eps^2 / (8 r)``, so they stay below ``f``), and
    the final pure translation of ``eps``; every piece at most ``piece_mm`` long (the
    motion validator's interval test needs margins of a few piece lengths: a turn moves
    the fragment's far end ``sqrt(r^2 + length^2) / r`` times faster than ``u``)."""
    opt = tilt_dock_optimum(u_a_mm, z_a_mm + eps_mm, r_mm)
    u_t = opt.tangent_u_mm
    k = max(int(np.ceil(tilt_arc_mm(u_t, r_mm) / eps_mm)), 1)
    u = np.linspace(u_t, 0.0, k + 1)
    curve = np.stack([u, tilt_curve_mm(u, r_mm) - eps_mm], axis=1)
    a = np.array([u_a_mm, z_a_mm])
    pts = np.vstack([a[None], curve, [[0.0, 0.0]]])
    return subdivided_2d(pts, piece_mm)


def subdivided_2d(points: FloatArray, step: float) -> FloatArray:
    """The same 2-D polyline, every segment cut into pieces at most ``step`` long."""
    return subdivided(points, step)  # dimension-agnostic


def relax_axis_witness(
    problem: PlanningProblem,
    positions_mm: FloatArray,
    lam: FloatArray,
    weight_mm_per_rad: float,
    edges_mm: tuple[float, ...] = (1.0, 0.5, 0.25),
    sweeps: int = 60,
    piece_mm: float = 0.02,
) -> tuple[FloatArray, FloatArray]:
    """Pull a witness taut: positions ``(N, 3)`` and rotation fractions ``lam`` ``(N,)``.

    The poses are ``(p_i, R_start exp(lam_i v_goal))`` (``v_goal`` the start-goal
    rotation vector): every rotation lies on that one geodesic, so the slerp between
    two of them *is* the configuration chart's straight line and the configuration
    length is ``sum sqrt(|dp|^2 + (r |v_goal| dlam)^2)``. Coarse to fine (edges at most
    ``edges_mm`` in ``(p, r |v_goal| lam)``), red-black sweeps move each inner vertex a
    fraction ``alpha`` towards its neighbours' midpoint (never longer), accepted only
    when the scene's motion validator passes both new motions; ``alpha`` doubles on
    success and halves on rejection; a motion counts as valid when the validator passes
    it cut into pieces of at most ``piece_mm``. Written apart from the planners' post-processing
    (only the scene's validity is shared), as the suite's optima must be.
    """
    from scipy.spatial.transform import Rotation

    mv = make_validators(problem.scene)
    r0 = problem.start.rotation
    vg = Rotation.from_matrix(r0.T @ problem.goal.rotation).as_rotvec()
    scale = weight_mm_per_rad * float(np.linalg.norm(vg))
    y = np.concatenate(
        [np.asarray(positions_mm, float), scale * np.asarray(lam, float)[:, None]], 1
    )

    def rot(col: FloatArray) -> FloatArray:
        frac = col / scale if scale > 0 else np.zeros_like(col)
        return np.asarray(r0 @ Rotation.from_rotvec(np.outer(frac, vg)).as_matrix(), dtype=float)

    def valid(a: FloatArray, b: FloatArray) -> np.ndarray:
        # every motion checked as pieces of at most piece_mm (the validator's interval
        # test proves a motion near contact only in short pieces)
        k = max(int(np.ceil(float(np.linalg.norm(b - a, axis=1).max()) / piece_mm)), 1)
        f = np.linspace(0.0, 1.0, k + 1)
        q = a[:, None, :] + f[None, :, None] * (b - a)[:, None, :]
        q0, q1 = q[:, :-1].reshape(-1, 4), q[:, 1:].reshape(-1, 4)
        ok = mv.check_motions(q0[:, :3], rot(q0[:, 3]), q1[:, :3], rot(q1[:, 3]))
        return np.asarray(ok, dtype=bool).reshape(a.shape[0], k).all(axis=1)

    for edge in edges_mm:
        y = subdivided_nd(y, edge)
        n = y.shape[0]
        alpha = np.ones(n)
        for _ in range(sweeps):
            before = float(np.linalg.norm(np.diff(y, axis=0), axis=1).sum())
            for first in (1, 2):
                idx = np.arange(first, n - 1, 2)
                if idx.size == 0:
                    continue
                cand = y[idx] + alpha[idx, None] * (0.5 * (y[idx - 1] + y[idx + 1]) - y[idx])
                m = idx.size
                ok = valid(np.concatenate([y[idx - 1], cand]), np.concatenate([cand, y[idx + 1]]))
                good = ok[:m] & ok[m:]
                y[idx[good]] = cand[good]
                alpha[idx[good]] = np.minimum(1.0, 2.0 * alpha[idx[good]])
                alpha[idx[~good]] *= 0.5
            if before - float(np.linalg.norm(np.diff(y, axis=0), axis=1).sum()) < 1e-5:
                break
    lam_out = y[:, 3] / scale if scale > 0 else np.zeros(y.shape[0])
    return y[:, :3], lam_out


def subdivided_nd(points: FloatArray, step: float) -> FloatArray:
    """The same polyline (any dimension), every segment cut into pieces <= ``step``."""
    p = np.asarray(points, dtype=float)
    out = []
    for a, b in itertools.pairwise(p):
        k = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
        out.append(a + np.linspace(0.0, 1.0, k + 1)[:-1, None] * (b - a))
    out.append(p[-1:])
    return np.vstack(out)


# ----------------------------------------------------------------------------------
# ``gate``: the solid fragment's top face beside and at the bone's end face (6-DOF)


@dataclass(frozen=True)
class DockGates:
    """The ``gate`` relaxation of a docking scenario (see :func:`gate_lower_bound`).

    Heights are relative to the bone's lower end face, ``rho`` is the reference point's
    horizontal distance from the bone axis, tilts are the angle (rad) of the fragment
    axis from the bone axis.

    Attributes
    ----------
    rho_a_mm, z_a_mm : float
        The start's ``rho`` and height (the start must be beside the bone:
        ``rho_a > bone_r + r``).
    dist_ab_mm : float
        Distance of the start and goal positions (3-D).
    tilt_a_rad : float
        The start's tilt (the goal is coaxial: tilt 0, on the face centre).
    theta_rad : float
        Rotation angle between the start and goal rotations.
    r_mm : float
        Fragment radius = the chart weight of the configuration metric.
    bone_r_mm : float
    tol_mm : float
        The validity's contact tolerance: a fragment point may lie this deep in the bone.
    lean_a_rad : float
        Azimuth of the start's lean (the fragment axis' horizontal part) measured from
        the start's own azimuth about the bone axis (used by :func:`lean_gate_lower_bound`).
    """

    rho_a_mm: float
    z_a_mm: float
    dist_ab_mm: float
    tilt_a_rad: float
    theta_rad: float
    r_mm: float
    bone_r_mm: float
    tol_mm: float
    lean_a_rad: float = 0.0

    @property
    def rho_2_mm(self) -> float:
        """``rho`` of the second gate (the reference point enters the bone's disc)."""
        return self.bone_r_mm - 2.0 * self.tol_mm

    def tilt_cap_rad(self, upper_mm: float) -> float:
        """A tilt no path shorter than ``upper_mm`` exceeds.

        A path whose tilt reaches ``T`` turns at least ``(T - t_a) + T`` (the tilt is
        1-Lipschitz in the rotation angle) and travels at least ``|A - B|``, so by
        Minkowski's inequality it is at least ``sqrt(|A - B|^2 + r^2 (2 T - t_a)^2)`` long.
        """
        excess = upper_mm**2 - self.dist_ab_mm**2
        if excess <= 0.0:
            return self.tilt_a_rad / 2.0
        return 0.5 * (float(np.sqrt(excess)) / self.r_mm + self.tilt_a_rad)

    def value_mm(self, x: FloatArray, phi_rad: float = 0.0) -> float:
        """The three-piece bound ``F(x)``, ``x = (rho1, z1, z2, a1, a2, a3)``, gate 1 at
        azimuth ``phi_rad`` from the start's (0: the planar distance ``|rho_a - rho1|``)."""
        return float(self._value_grad(np.asarray(x, float), np.cos(phi_rad), np.sin(phi_rad))[0])

    def _value_grad(
        self, x: FloatArray, cphi: float = 1.0, sphi: float = 0.0
    ) -> tuple[float, FloatArray]:
        rho1, z1, z2, a1, a2, a3 = x
        r, rho2 = self.r_mm, self.rho_2_mm
        v1 = np.array([self.rho_a_mm - rho1 * cphi, rho1 * sphi, self.z_a_mm - z1, r * a1])
        v2 = np.array([rho1 - rho2, z1 - z2, r * a2])
        v3 = np.array([rho2, z2, r * a3])
        n1, n2, n3 = (float(np.linalg.norm(v)) for v in (v1, v2, v3))
        g = np.zeros(6)
        g[0] = (-cphi * v1[0] + sphi * v1[1]) / n1 + v2[0] / n2
        g[1] = -v1[2] / n1 + v2[1] / n2
        g[2] = -v2[1] / n2 + v3[1] / n3
        g[3] = r * v1[3] / n1
        g[4] = r * v2[2] / n2
        g[5] = r * v3[2] / n3
        return n1 + n2 + n3, g


@dataclass(frozen=True)
class GateBound:
    """Result of :func:`gate_lower_bound`.

    Attributes
    ----------
    lower_mm : float
        Certified: no valid motion is shorter (configuration metric).
    value_mm : float
        The relaxed problem's value at the best point found (``>= lower_mm``; their
        difference is the branch-and-bound's remaining gap).
    tilt1_rad, tilt2_rad : float
        Tilts at the two gates of that point.
    point : (6,) float
        ``(rho1, z1, z2, a1, a2, a3)`` of that point (mm, mm, mm, rad, rad, rad).
    cells : int
        Cells of ``(tilt1, tilt2)`` evaluated.
    """

    lower_mm: float
    value_mm: float
    tilt1_rad: float
    tilt2_rad: float
    point: FloatArray
    cells: int


def _interval_gap(lo0: float, hi0: float, lo1: float, hi1: float) -> float:
    """Smallest ``|x - y|`` over ``x in [lo0, hi0]``, ``y in [lo1, hi1]``."""
    return max(0.0, lo1 - hi0, lo0 - hi1)


def _min_linear_a(c: FloatArray, lo: FloatArray, hi: FloatArray, rows: FloatArray) -> float:
    """Exact ``min c . a`` over ``{lo <= a <= hi, rows[:, :3] . a >= rows[:, 3]}`` (3-D).

    A bounded polytope's linear minimum is at a vertex: every vertex is the solution of
    three of its bounding planes, so all triples are solved and the feasible ones
    compared (``+inf`` when there is none).
    """
    planes = [(np.eye(3)[i], lo[i]) for i in range(3)] + [(np.eye(3)[i], hi[i]) for i in range(3)]
    planes += [(row[:3], row[3]) for row in rows]
    best = np.inf
    for (n0, b0), (n1, b1), (n2, b2) in itertools.combinations(planes, 3):
        m = np.stack([n0, n1, n2])
        if abs(np.linalg.det(m)) < 1e-12:
            continue
        a = np.linalg.solve(m, np.array([b0, b1, b2]))
        tol = 1e-9 * (1.0 + np.abs(a).max())
        if (
            np.all(a >= lo - tol)
            and np.all(a <= hi + tol)
            and np.all(rows[:, :3] @ a >= rows[:, 3] - tol)
        ):
            best = min(best, float(c @ a))
    return best


def gate_cell_bound(
    g: DockGates, t1: tuple[float, float], t2: tuple[float, float], upper_mm: float
) -> tuple[float, float, FloatArray]:
    """``(certified lower bound, value at the solver's point, that point)`` of one cell.

    The cell ``t1 = (lo, hi)``, ``t2 = (lo, hi)`` of gate tilts relaxes the gates'
    constraints to their loosest over the cell (see :func:`gate_lower_bound`), which
    leaves a convex program in ``x = (rho1, z1, z2, a1, a2, a3)``: ``F`` is a sum of
    Euclidean norms of affine maps, the constraints are linear. SLSQP finds a point
    ``x*``; convexity gives ``F(y) >= F(x*) + grad F(x*) . (y - x*)`` for every ``y``,
    and the linear term's minimum over the constraint polytope (a box for ``rho1, z1,
    z2``; the ``a`` part by exact vertex enumeration) makes that a certified lower bound,
    whatever the solver's accuracy. The polytope is cut to ``z1 >= z_a - U``, ``z2 >= -U``,
    ``a_k <= U / r`` (``U = upper_mm``): outside, ``F > U``, so the bound is
    ``min(that, U)``.
    """
    r, tol, big = g.r_mm, g.tol_mm, upper_mm
    lo = np.array(
        [
            g.bone_r_mm + r * np.cos(t1[1]) - tol,
            g.z_a_mm - big,
            -big,
            _interval_gap(g.tilt_a_rad, g.tilt_a_rad, *t1),
            _interval_gap(*t1, *t2),
            t2[0],
        ]
    )
    hi = np.array(
        [
            g.bone_r_mm + r * np.cos(t1[0]) - tol,
            r * np.sin(t1[1]) + tol,
            tol,
            big / r,
            big / r,
            big / r,
        ]
    )
    # a1 + a2 + a3 >= theta, a2 + a3 >= t1_lo, a1 + a2 >= gap(t_a, t2)
    rows = np.array(
        [
            [1.0, 1.0, 1.0, g.theta_rad],
            [0.0, 1.0, 1.0, t1[0]],
            [1.0, 1.0, 0.0, _interval_gap(g.tilt_a_rad, g.tilt_a_rad, *t2)],
        ]
    )
    return _cell_program(g, lo, hi, rows, upper_mm)


def _cell_program(
    g: DockGates,
    lo: FloatArray,
    hi: FloatArray,
    rows: FloatArray,
    upper_mm: float,
    cphi: float = 1.0,
    sphi: float = 0.0,
) -> tuple[float, float, FloatArray]:
    """The convex program of one cell: ``min F`` over ``lo <= x <= hi``,
    ``rows[:, :3] . (a1, a2, a3) >= rows[:, 3]`` (see :func:`gate_cell_bound`), gate 1's
    azimuth entering the first piece as ``(cphi, sphi)``; ``(bound, value, point)``."""
    from scipy.optimize import minimize

    if np.any(lo > hi):
        return np.inf, np.inf, 0.5 * (lo + hi)
    x0 = np.clip(np.array([hi[0], min(hi[1], 0.0), min(hi[2], 0.0), lo[3], lo[4], lo[5]]), lo, hi)
    x0[3:] += max(0.0, (g.theta_rad - x0[3:].sum()) / 3.0)
    x0 = np.clip(x0, lo, hi)
    cons = [
        {"type": "ineq", "fun": lambda x, k=k: float(np.r_[0, 0, 0, rows[k, :3]] @ x - rows[k, 3])}
        for k in range(3)
    ]
    res = minimize(
        lambda x: g._value_grad(x, cphi, sphi),
        x0,
        jac=True,
        method="SLSQP",
        bounds=list(zip(lo, hi, strict=True)),
        constraints=cons,
        options={"ftol": 1e-13, "maxiter": 400},
    )
    x = np.clip(np.asarray(res.x, float), lo, hi)
    f, grad = g._value_grad(x, cphi, sphi)
    # the linear term's minimum: box part in closed form, the a part by vertices
    box = np.where(grad[:3] >= 0.0, lo[:3], hi[:3])
    lin = float(grad[:3] @ (box - x[:3]))
    lin += _min_linear_a(grad[3:], lo[3:], hi[3:], rows) - float(grad[3:] @ x[3:])
    bound = f + lin - 1e-9 * (1.0 + abs(f))
    return min(bound, upper_mm), f, x


def gate_lower_bound(
    g: DockGates,
    upper_mm: float,
    gap_mm: float = 2e-3,
    start_cells: int = 12,
    max_cells: int = 200_000,
) -> GateBound:
    """Certified lower bound of the configuration length of a docking motion.

    The argument (also in the README). Let ``r`` be the fragment radius (the chart
    weight), ``R_b`` the bone radius, ``tau`` the contact tolerance; heights ``z`` are
    relative to the bone's lower face, ``rho`` the reference point's distance from
    the bone axis, ``t`` the fragment axis' tilt from the bone axis.

    1. *Beside the bone.* The top face is a disc of radius ``r`` about ``p`` with normal
       ``n`` at tilt ``t``; its horizontal projection is an ellipse with semi-axes ``r``
       and ``r cos t``, so for every ``s <= r cos t`` a face point ``q`` lies
       horizontally ``s`` from ``p`` towards the bone axis, and ``z_q >= z_p - s tan t``
       (the face's slope is ``tan t``). If ``rho_p - s < R_b - tau`` and ``z_q > tau``
       (and ``z_q < z_max - z_face - tau``, true in the workspace) that point is more
       than ``tau`` inside the bone. So a valid pose with ``rho_p < R_b + r cos t - tau``
       has ``z_p <= tau + tan t * max(0, rho_p - R_b + tau)`` -- attained by a face
       leaning towards the bone, pivoting on the end face's edge (tests).
    2. *Gates.* Tilts above ``T`` (:meth:`DockGates.tilt_cap_rad`) make a path longer
       than ``U``. Below, ``f = rho - R_b - r cos t + tau`` is continuous along a motion,
       positive at the start and negative when the reference point first reaches
       ``rho = R_b - 2 tau`` (gate 2, at ``s2``: there ``p`` itself, a fragment point,
       is ``min(2 tau, z)`` deep in the bone, so ``z_2 <= tau``). At the last zero
       ``s1 < s2`` of ``f`` (gate 1) the inequality of 1 holds on ``(s1, s2]``, so by
       continuity ``rho_1 = R_b + r cos t_1 - tau``, ``z_1 <= tau + r sin t_1``.
    3. *Pieces.* Each of the three pieces (start -> gate 1 -> gate 2 -> goal) is, by
       Minkowski's inequality and ``|dv| >= |omega|``, at least
       ``sqrt(|d(rho, z)|^2 + r^2 a_k^2)`` long, ``a_k`` the angle it turns
       (``int |omega|``), with ``a1 >= |t_a - t_1|``, ``a2 >= |t_1 - t_2|``,
       ``a3 >= t_2``, ``a1 + a2 + a3 >= theta``, ``a2 + a3 >= t_1``, ``a1 + a2 >= |t_a -
       t_2|`` (the tilt is 1-Lipschitz in the rotation angle; rotation angles obey the
       triangle inequality) and ``|d(rho, z)|`` bounded by the planar distance.
    4. *Minimum.* Over ``(t_1, t_2) in [0, T]^2``: branch and bound on cells, each
       bounded by :func:`gate_cell_bound`; a cell is split in four while its bound is
       below the best value found minus ``gap_mm``. The result is the smallest bound of
       the remaining cells (and never above ``U``).
    """
    import heapq

    t_cap = g.tilt_cap_rad(upper_mm)
    if not t_cap < 0.5 * np.pi - 1e-6:
        raise ValueError(f"gate: tilt cap {t_cap} rad must stay below pi/2 (upper {upper_mm})")
    if not g.rho_a_mm > g.bone_r_mm + g.r_mm:
        raise ValueError(f"gate: the start (rho {g.rho_a_mm}) must be beside the bone")
    edges = np.linspace(0.0, t_cap, start_cells + 1)
    heap: list[tuple[float, int, tuple[float, float], tuple[float, float]]] = []
    best = (np.inf, 0.0, 0.0, np.zeros(6))
    cells = 0
    done_bound = np.inf
    tick = 0

    def push(c1: tuple[float, float], c2: tuple[float, float]) -> None:
        nonlocal best, cells, tick
        lb, val, _ = gate_cell_bound(g, c1, c2, upper_mm)
        cells += 1
        if np.isfinite(val):
            # the cell's centre as an exact (unrelaxed) point: a value of the true problem
            m1, m2 = 0.5 * (c1[0] + c1[1]), 0.5 * (c2[0] + c2[1])
            _, vc, xc = gate_cell_bound(g, (m1, m1), (m2, m2), upper_mm)
            cells += 1
            if vc < best[0]:
                best = (vc, m1, m2, xc)
        tick += 1
        heapq.heappush(heap, (lb, tick, c1, c2))

    for i in range(start_cells):
        for j in range(start_cells):
            push((edges[i], edges[i + 1]), (edges[j], edges[j + 1]))
    while heap:
        lb, _, c1, c2 = heapq.heappop(heap)
        if lb >= best[0] - gap_mm or cells >= max_cells:
            done_bound = lb
            break
        h1, h2 = 0.5 * (c1[0] + c1[1]), 0.5 * (c2[0] + c2[1])
        for a in ((c1[0], h1), (h1, c1[1])):
            for b in ((c2[0], h2), (h2, c2[1])):
                push(a, b)
    lower = min(done_bound, upper_mm)
    return GateBound(float(lower), float(best[0]), float(best[1]), float(best[2]), best[3], cells)


def _cos_range(x0: float, x1: float) -> tuple[float, float]:
    """``(min, max)`` of ``cos`` over ``[x0, x1]`` (exact)."""
    lo, hi = sorted((float(np.cos(x0)), float(np.cos(x1))))
    k0, k1 = int(np.ceil(x0 / np.pi)), int(np.floor(x1 / np.pi))
    for k in range(k0, k1 + 1):
        hi = 1.0 if k % 2 == 0 else hi
        lo = -1.0 if k % 2 else lo
    return lo, hi


Box4 = tuple[tuple[float, float], tuple[float, float], tuple[float, float], tuple[float, float]]


def lean_cell_bound(g: DockGates, cell: Box4, upper_mm: float) -> tuple[float, float, FloatArray]:
    """:func:`gate_cell_bound` with gate 1's lean and azimuth: ``cell`` = ranges of
    ``(t1, beta1, phi1, t2)`` (``beta1`` the lean's azimuth, ``phi1`` the reference
    point's, both from the start's azimuth). See :func:`lean_gate_lower_bound`."""
    (t_lo, t_hi), (b_lo, b_hi), (f_lo, f_hi), t2 = cell
    r, tol, big = g.r_mm, g.tol_mm, upper_mm
    # slope of the face towards the bone axis: w = tan(t1) cos(gamma), cos(gamma) = -cos(beta - phi)
    cmin, cmax = _cos_range(b_lo - f_hi, b_hi - f_lo)
    c_lo, c_hi = -cmax, -cmin
    tl, th = np.tan(t_lo), np.tan(t_hi)
    w_lo, w_hi = min(tl * c_lo, th * c_lo), max(tl * c_hi, th * c_hi)
    p_lo, p_hi = float(np.arctan(w_lo)), float(np.arctan(w_hi))
    small = 0.0 if p_lo <= 0.0 <= p_hi else min(abs(p_lo), abs(p_hi))
    large = max(abs(p_lo), abs(p_hi))
    # the lean's turn from the start's axis: at least the centre's less the cell's radius
    n_a = np.array(
        [
            np.sin(g.tilt_a_rad) * np.cos(g.lean_a_rad),
            np.sin(g.tilt_a_rad) * np.sin(g.lean_a_rad),
            np.cos(g.tilt_a_rad),
        ]
    )
    tc, bc = 0.5 * (t_lo + t_hi), 0.5 * (b_lo + b_hi)
    n_c = np.array([np.sin(tc) * np.cos(bc), np.sin(tc) * np.sin(bc), np.cos(tc)])
    radius = 0.5 * (t_hi - t_lo) + np.sin(t_hi) * 0.5 * (b_hi - b_lo)
    turn = float(np.arccos(np.clip(n_a @ n_c, -1.0, 1.0))) - radius
    lo = np.array(
        [
            g.bone_r_mm + r * np.cos(large) - tol,
            g.z_a_mm - big,
            -big,
            max(turn, _interval_gap(g.tilt_a_rad, g.tilt_a_rad, t_lo, t_hi)),
            _interval_gap(t_lo, t_hi, *t2),
            t2[0],
        ]
    )
    hi = np.array(
        [
            g.bone_r_mm + r * np.cos(small) - tol,
            r * np.sin(p_hi) + tol,
            tol,
            big / r,
            big / r,
            big / r,
        ]
    )
    rows = np.array(
        [
            [1.0, 1.0, 1.0, g.theta_rad],
            [0.0, 1.0, 1.0, t_lo],
            [1.0, 1.0, 0.0, _interval_gap(g.tilt_a_rad, g.tilt_a_rad, *t2)],
        ]
    )
    phi_m = min(max(0.0, f_lo), f_hi)  # the azimuth nearest the start's
    return _cell_program(g, lo, hi, rows, upper_mm, float(np.cos(phi_m)), float(np.sin(phi_m)))


@dataclass(frozen=True)
class LeanGateBound:
    """Result of :func:`lean_gate_lower_bound` (as :class:`GateBound`; ``cell`` is the
    point's ``(t1, beta1, phi1, t2)``, rad; ``complete`` False when ``max_cells`` ended
    the search before the gap was reached -- the bound is still certified)."""

    lower_mm: float
    value_mm: float
    cell: tuple[float, float, float, float]
    point: FloatArray
    cells: int
    complete: bool


def lean_gate_lower_bound(
    g: DockGates,
    upper_mm: float,
    gap_mm: float = 1e-2,
    grid: tuple[int, int, int, int] = (6, 12, 12, 1),
    max_cells: int = 400_000,
) -> LeanGateBound:
    """The gate bound with gate 1's lean direction (certified; see the README).

    Step 1 of :func:`gate_lower_bound` with the lean: the face's slope along the
    direction ``d`` towards the bone axis is ``w = tan t cos gamma`` (``gamma`` the
    angle between the lean and ``d``; ``cos gamma = -cos(beta - phi)``), and its extent
    along ``d`` is ``r / sqrt(1 + w^2)``. With ``psi = atan w``: a face point
    ``s <= r cos psi`` towards the axis lies at ``z_p - s tan psi``, so a valid pose
    with ``rho_p < R_b + r cos psi - tau`` has ``z_p <= tau + tan psi max(0, rho_p - R_b
    + tau)`` when ``psi >= 0`` and ``z_p <= tau + r sin psi`` when ``psi < 0``; gate 1
    (the last zero of ``rho - R_b - r cos psi + tau``, continuous in the pose) lies at
    ``rho_1 = R_b + r cos psi_1 - tau``, ``z_1 <= tau + r sin psi_1``. The first piece
    is at least ``sqrt(|A - Q_1|^2 + r^2 a_1^2)`` with the 3-D distance (gate 1 at
    azimuth ``phi_1``) and ``a_1`` at least the angle between the start's axis and
    gate 1's (``|dn| <= |omega|``). Branch and bound over ``(t_1, beta_1, phi_1, t_2)``,
    each cell relaxed to its loosest constants (:func:`lean_cell_bound`), the cell with
    the smallest bound split in two along its widest dimension (scaled to mm). With
    ``grid[3] = 1`` (the default) ``t_2`` is never split: it stays free over ``[0, T]``,
    so only ``a_2 + a_3 >= t_1`` and ``a_1 + a_2 + a_3 >= theta`` bind the angles after
    gate 1 (a 3-D search; splitting ``t_2`` as well costs far more cells).
    """
    import heapq

    t_cap = g.tilt_cap_rad(upper_mm)
    if not t_cap < 0.5 * np.pi - 1e-6:
        raise ValueError(f"gate: tilt cap {t_cap} rad must stay below pi/2 (upper {upper_mm})")
    if not g.rho_a_mm > g.bone_r_mm + g.r_mm:
        raise ValueError(f"gate: the start (rho {g.rho_a_mm}) must be beside the bone")
    ranges = [(0.0, t_cap), (-np.pi, np.pi), (-np.pi, np.pi), (0.0, t_cap)]
    scale = [g.r_mm, g.r_mm, g.bone_r_mm + g.r_mm, g.r_mm if grid[3] > 1 else 0.0]
    heap: list[tuple[float, int, Box4]] = []
    best: tuple[float, tuple[float, float, float, float], FloatArray] = (
        np.inf,
        (0.0, 0.0, 0.0, 0.0),
        np.zeros(6),
    )
    cells = 0

    def evaluate_centre(cell: Box4) -> None:
        nonlocal best, cells
        # dimensions that are never split (t2 with grid 1) stay free: an exact point
        c = tuple(0.5 * (a + b) for a, b in cell)
        point: Box4 = tuple(  # type: ignore[assignment]
            (v, v) if s > 0.0 else iv for v, iv, s in zip(c, cell, scale, strict=True)
        )
        _, val, x = lean_cell_bound(g, point, upper_mm)
        cells += 1
        if val < best[0]:
            best = (val, c, x)  # type: ignore[assignment]

    def push(cell: Box4) -> None:
        nonlocal cells
        lb, _, _ = lean_cell_bound(g, cell, upper_mm)
        cells += 1
        heapq.heappush(heap, (lb, cells, cell))

    edges = [np.linspace(a, b, k + 1) for (a, b), k in zip(ranges, grid, strict=True)]
    for idx in itertools.product(*(range(k) for k in grid)):
        cell: Box4 = tuple(  # type: ignore[assignment]
            (float(e[i]), float(e[i + 1])) for e, i in zip(edges, idx, strict=True)
        )
        push(cell)
    complete = False
    while heap:
        lb, _, cell = heapq.heappop(heap)
        evaluate_centre(cell)
        if lb >= best[0] - gap_mm:
            complete = True
            break
        if cells >= max_cells:
            break
        widths = [
            (b - a) * s * (np.sin(cell[0][1]) if k == 1 else 1.0)
            for k, ((a, b), s) in enumerate(zip(cell, scale, strict=True))
        ]
        k = int(np.argmax(widths))
        a, b = cell[k]
        m = 0.5 * (a + b)
        for part in ((a, m), (m, b)):
            child = list(cell)
            child[k] = part
            push(tuple(child))  # type: ignore[arg-type]
    lower = min(lb, upper_mm)
    return LeanGateBound(float(lower), float(best[0]), best[1], best[2], cells, complete)


# ----------------------------------------------------------------------------------
# ``sixdof_dock``'s best known path: a checked optimisation in the full pose space


def chart_rotations(r0: FloatArray, chart_mm: FloatArray, weight_mm_per_rad: float) -> FloatArray:
    """``(N, 3, 3)`` rotations ``R_0 exp(w / r)`` of chart rotation parts ``w`` ``(N, 3)`` mm."""
    from scipy.spatial.transform import Rotation

    v = np.asarray(chart_mm, dtype=float).reshape(-1, 3) / weight_mm_per_rad
    rel = Rotation.from_rotvec(v).as_matrix().reshape(-1, 3, 3)
    return np.asarray(np.asarray(r0, dtype=float)[None] @ rel, dtype=float)


def chart_of_poses(poses: list[Pose], weight_mm_per_rad: float) -> FloatArray:
    """``(N, 6)`` configurations ``x = [p, r rotvec(R_0^T R)]`` of poses (``R_0`` the first's)."""
    from scipy.spatial.transform import Rotation

    r0 = poses[0].rotation
    p = np.stack([q.position_mm for q in poses])
    v = np.stack([Rotation.from_matrix(r0.T @ q.rotation).as_rotvec() for q in poses])
    return np.asarray(np.concatenate([p, weight_mm_per_rad * v], axis=1), dtype=float)


def chart_poses(problem: PlanningProblem, x: FloatArray, weight_mm_per_rad: float) -> list[Pose]:
    """The poses of configurations ``x`` ``(N, 6)`` (chart about the start rotation)."""
    x = np.asarray(x, dtype=float)
    rot = chart_rotations(problem.start.rotation, x[:, 3:], weight_mm_per_rad)
    return [Pose(p.copy(), rm) for p, rm in zip(x[:, :3], rot, strict=True)]


def chart_path_length_mm(x: FloatArray) -> float:
    """Configuration length ``sum |x_{i+1} - x_i|`` of a chart polyline ``(N, 6)``."""
    return float(np.linalg.norm(np.diff(np.asarray(x, dtype=float), axis=0), axis=1).sum())


def chart_motions_valid(
    problem: PlanningProblem,
    a: FloatArray,
    b: FloatArray,
    weight_mm_per_rad: float,
    piece_mm: float = 0.02,
) -> np.ndarray:
    """``(M,)`` bool: which chart motions ``a -> b`` (``(M, 6)`` each) the validator accepts.

    A motion is the chart's straight line (position linear, rotation ``R_0 exp(w(t) /
    r)``), the planners' motion in orientation "plan", whose length in the
    configuration metric is ``|b - a|`` exactly. Each is cut into pieces at most
    ``piece_mm`` long in ``x`` and every piece passed to
    :meth:`planning.validity.MotionValidator.check_sampled` with its chart rotations
    and its angle bound ``|dw| / r`` (the chart's exponential Jacobian has norm <= 1).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    mv = make_validators(problem.scene)
    r0 = problem.start.rotation
    k = max(int(np.ceil(float(np.linalg.norm(b - a, axis=1).max()) / piece_mm)), 1)
    f = np.linspace(0.0, 1.0, k + 1)
    q = a[:, None, :] + f[None, :, None] * (b - a)[:, None, :]
    q0, q1 = q[:, :-1].reshape(-1, 6), q[:, 1:].reshape(-1, 6)
    angles = np.linalg.norm(q1[:, 3:] - q0[:, 3:], axis=1) / weight_mm_per_rad

    def at(sub: np.ndarray, owner: np.ndarray, frac: FloatArray) -> FloatArray:
        s = q0[sub][owner, 3:]
        w = s + frac[:, None] * (q1[sub][owner, 3:] - s)
        return chart_rotations(r0, w, weight_mm_per_rad)

    ok = mv.check_sampled(
        np.ascontiguousarray(q0[:, :3]), np.ascontiguousarray(q1[:, :3]), angles, at
    )
    return np.asarray(ok, dtype=bool).reshape(a.shape[0], k).all(axis=1)


def chart_path_valid(
    problem: PlanningProblem, x: FloatArray, weight_mm_per_rad: float, piece_mm: float = 0.02
) -> np.ndarray:
    """``(N-1,)`` bool: which motions of a chart polyline ``x`` ``(N, 6)`` are valid
    (:func:`chart_motions_valid`)."""
    x = np.asarray(x, dtype=float)
    return chart_motions_valid(problem, x[:-1], x[1:], weight_mm_per_rad, piece_mm)


@dataclass(frozen=True)
class Shortening:
    """What random perturbations of a path's waypoints found (:func:`shortening_moves`).

    Attributes
    ----------
    trials : int
    shorter : int
        Perturbed paths shorter than the path.
    valid : int
        Of those, how many the validator accepts.
    best_mm : float
        The largest shortening among the valid ones (0 when none).
    """

    trials: int
    shorter: int
    valid: int
    best_mm: float


def shortening_moves(
    problem: PlanningProblem,
    x: FloatArray,
    weight_mm_per_rad: float,
    rng: np.random.Generator,
    trials: int = 2000,
    scales_mm: tuple[float, ...] = (1e-3, 1e-2, 0.1, 0.5),
    piece_mm: float = 0.02,
) -> Shortening:
    """Local-optimality check: random moves of the waypoints, judged by the validator.

    Each trial moves either one inner waypoint (``x[1]`` .. ``x[-2]``) or a window of
    up to 8 consecutive ones (a sine bump) by a random 6-D direction of one of
    ``scales_mm``; a perturbed path shorter than ``x`` is kept when every motion it
    changes passes :func:`chart_motions_valid`.
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[0] - 1
    base = chart_path_length_mm(x)
    cands: list[tuple[FloatArray, int, int, float]] = []
    for _ in range(trials):
        scale = float(scales_mm[int(rng.integers(len(scales_mm)))])
        if rng.random() < 0.5:
            lo = int(rng.integers(1, n))
            hi = lo + 1
            w = np.ones(1)
        else:
            width = int(rng.integers(2, 9))
            lo = int(rng.integers(1, max(n - width, 1) + 1))
            hi = min(lo + width, n)
            w = np.sin(np.pi * (np.arange(hi - lo) + 1.0) / (hi - lo + 1))
        d = rng.normal(size=6)
        y = x.copy()
        y[lo:hi] += scale * w[:, None] * (d / np.linalg.norm(d))[None]
        gain = base - chart_path_length_mm(y)
        if gain > 0.0:
            cands.append((y, lo - 1, hi + 1, gain))
    if not cands:
        return Shortening(trials, 0, 0, 0.0)
    a = np.concatenate([y[i : j - 1] for y, i, j, _ in cands])
    b = np.concatenate([y[i + 1 : j] for y, i, j, _ in cands])
    ok = chart_motions_valid(problem, a, b, weight_mm_per_rad, piece_mm)
    sizes = np.cumsum([0] + [j - 1 - i for _, i, j, _ in cands])
    good = [bool(ok[s:e].all()) for s, e in itertools.pairwise(sizes)]
    gains = [g for (_, _, _, g), v in zip(cands, good, strict=True) if v]
    return Shortening(trials, len(cands), len(gains), float(max(gains, default=0.0)))


def fragment_bone_clearance_mm(
    problem: PlanningProblem, x: FloatArray, weight_mm_per_rad: float
) -> FloatArray:
    """``(N,)`` signed fragment-bone clearance (mm) at configurations ``x`` ``(N, 6)``.

    The smooth constraint of :func:`optimise_dock_path`: the lower end of
    :func:`planning.collision.cylinder_cylinder_clearance_mm`'s bracket (the distance
    within 1e-6 mm when apart), fragment from ``p`` along platform ``-z``. Only a
    guide: the path found is judged by :func:`chart_path_valid`.
    """
    from planning.collision import cylinder_cylinder_clearance_mm

    sc = problem.scene
    bone, frag = sc.bone, sc.fragment
    assert bone is not None and frag is not None
    x = np.asarray(x, dtype=float).reshape(-1, 6)
    p = x[:, :3]
    axis = chart_rotations(problem.start.rotation, x[:, 3:], weight_mm_per_rad)[:, :, 2]
    c = np.asarray(bone.center_xy_mm, dtype=float)
    lower, _ = cylinder_cylinder_clearance_mm(
        p,
        p - frag.length_mm * axis,
        frag.radius_mm,
        np.array([c[0], c[1], bone.z_min_mm]),
        np.array([c[0], c[1], bone.z_max_mm]),
        bone.radius_mm,
    )
    return np.asarray(lower, dtype=float)


@dataclass(frozen=True)
class DockPath:
    """A pose path of :func:`optimise_dock_path`.

    Attributes
    ----------
    x : (N + 1, 6) float
        Configurations ``[p_mm, r rotvec(R_start^T R)]``; ``x[0]`` the start, ``x[-1]``
        the goal, ``x[-2]`` the goal rotation ``tail_mm`` below the goal (the last motion
        a pure translation into face contact).
    length_mm : float
        Configuration length.
    margin_mm : float
        Clearance demanded at every constraint sample.
    min_sampled_clearance_mm : float
        Smallest clearance on a fine grid of every motion but the tail (64 per motion).
    iterations : int
        SLSQP iterations, summed over the exchange rounds.
    rounds : int
        Exchange rounds (a round adds each motion's worst fine-grid point below
        ``margin_mm / 2`` as a constraint sample).
    converged : bool
        The last round added none (every fine-grid point keeps ``margin_mm / 2``).
    """

    x: FloatArray
    length_mm: float
    margin_mm: float
    min_sampled_clearance_mm: float
    iterations: int
    rounds: int
    converged: bool


def resample_chart_path(x: FloatArray, edges: int) -> FloatArray:
    """The chart polyline ``(M, 6)`` resampled as ``edges`` equal pieces (by arc length)."""
    x = np.asarray(x, dtype=float)
    cs = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(x, axis=0), axis=1))])
    t = np.linspace(0.0, cs[-1], edges + 1)
    return np.stack([np.interp(t, cs, x[:, j]) for j in range(x.shape[1])], axis=1)


def optimise_dock_path(
    problem: PlanningProblem,
    x_init: FloatArray,
    weight_mm_per_rad: float,
    margin_mm: float,
    tail_mm: float,
    samples: int = 4,
    spacing: float = 0.01,
    max_rounds: int = 10,
    max_iterations: int = 1000,
) -> DockPath:
    """Shortest chart polyline with its fragment-bone clearance ``>= margin_mm``.

    Minimises the configuration length of ``N`` motions (``N = len(x_init) - 1``;
    the start and goal fixed, ``x[-2]`` fixed ``tail_mm`` below the goal with the goal
    rotation) by SLSQP, subject to :func:`fragment_bone_clearance_mm` ``>= margin_mm``
    at ``samples`` points of each motion (gradients by central differences in ``x``,
    chained to both ends). The objective adds ``spacing / 2 * (N - 1) * sum |dx_i|^2``
    over the ``N - 1`` motions before the tail: for a given shape that sum is smallest,
    ``L^2 / (N - 1)``, at equal spacing, where the objective is ``L + spacing L^2 / 2``,
    increasing in the length ``L``; so the term only keeps the waypoints evenly spread
    and does not move the optimal shape. Semi-infinite exchange:
    after each solve every motion is sampled 64 times, and where the clearance falls
    below ``margin_mm / 2`` its worst point is added as a constraint sample; repeated
    until none does (or ``max_rounds``). Not a planner: the result is only a candidate
    for :func:`chart_path_valid`, which judges it.
    """
    from scipy.optimize import minimize

    r = weight_mm_per_rad
    x_start = chart_of_poses([problem.start], r)[0]
    x_goal = chart_of_poses([problem.start, problem.goal], r)[1]
    y = np.array(x_init, dtype=float)
    n = y.shape[0] - 1
    if n < 3:
        raise ValueError(f"optimise_dock_path needs at least 3 motions, got {n}")
    y[0], y[-1] = x_start, x_goal
    y[-2] = x_goal - np.array([0.0, 0.0, tail_mm, 0.0, 0.0, 0.0])
    free = n - 2  # waypoints 1 .. n - 2
    step = 1e-4
    eye = np.eye(6) * step

    def full(z: FloatArray) -> FloatArray:
        out = y.copy()
        out[1 : n - 1] = z.reshape(free, 6)
        return out

    def objective(z: FloatArray) -> tuple[float, FloatArray]:
        q = full(z)[:n]
        d = np.diff(q, axis=0)
        length = np.sqrt((d * d).sum(axis=1) + 1e-12)
        u = d / length[:, None] + spacing * (n - 1) * d
        g = np.zeros_like(q)
        g[1:] += u
        g[:-1] -= u
        value = float(length.sum() + 0.5 * spacing * (n - 1) * (d * d).sum())
        return value, g[1 : n - 1].ravel()

    def constraint(e: np.ndarray, f: FloatArray) -> dict[str, object]:
        """Clearance >= margin at fractions ``f`` of motions ``e`` (SLSQP's form)."""

        def points(z: FloatArray) -> FloatArray:
            q = full(z)
            return q[e] + f[:, None] * (q[e + 1] - q[e])

        def cons(z: FloatArray) -> FloatArray:
            return fragment_bone_clearance_mm(problem, points(z), r) - margin_mm

        def cons_jac(z: FloatArray) -> FloatArray:
            p = points(z)
            m = p.shape[0]
            hi = fragment_bone_clearance_mm(problem, (p[:, None] + eye[None]).reshape(-1, 6), r)
            lo = fragment_bone_clearance_mm(problem, (p[:, None] - eye[None]).reshape(-1, 6), r)
            g = ((hi - lo) / (2 * step)).reshape(m, 6)
            jac = np.zeros((m, n + 1, 6))
            jac[np.arange(m), e] += (1.0 - f)[:, None] * g
            jac[np.arange(m), e + 1] += f[:, None] * g
            return jac[:, 1 : n - 1].reshape(m, -1)

        return {"type": "ineq", "fun": cons, "jac": cons_jac}

    base = np.arange(1, samples + 1) / samples
    edge = np.repeat(np.arange(n - 1), samples)
    frac = np.tile(base, n - 1)
    keep = ~((edge == n - 2) & (frac == 1.0))  # x[-2] is fixed, not constrained
    edge, frac = edge[keep], frac[keep]
    fine = np.linspace(0.0, 1.0, 65)[1:-1]
    iterations = 0
    rounds = 0
    worst = -np.inf
    converged = False
    for round_no in range(1, max_rounds + 1):
        rounds = round_no
        res = minimize(
            objective,
            y[1 : n - 1].ravel(),
            jac=True,
            method="SLSQP",
            constraints=[constraint(edge.copy(), frac.copy())],
            options={"maxiter": max_iterations, "ftol": 1e-10},
        )
        iterations += int(res.nit)
        y = full(res.x)
        grid = y[: n - 1, None] + fine[None, :, None] * (y[1:n] - y[: n - 1])[:, None]
        cf = fragment_bone_clearance_mm(problem, grid.reshape(-1, 6), r).reshape(n - 1, -1)
        at = fragment_bone_clearance_mm(problem, y[1 : n - 1], r)
        worst = float(min(cf.min(), at.min()))
        add = np.flatnonzero(cf.min(axis=1) < 0.5 * margin_mm)
        if add.size == 0:
            converged = True
            break
        edge = np.concatenate([edge, add])
        frac = np.concatenate([frac, fine[cf[add].argmin(axis=1)]])
    return DockPath(y, chart_path_length_mm(y), margin_mm, worst, iterations, rounds, converged)


def chart_path_certificate(
    problem: PlanningProblem,
    x: FloatArray,
    weight_mm_per_rad: float,
    step_mm: float,
    motions_per_call: int = 4,
) -> tuple[float, str, int]:
    """The independent certificate's verdict on a chart polyline, densely sampled.

    Every motion is sampled at most ``step_mm`` apart in ``x`` and the samples are
    passed to :func:`planning.certify.pose_sequence_conditions` (the certificate's own
    geometry and its between-samples rate bounds), ``motions_per_call`` consecutive
    motions at a time (each call's first sample is the previous call's last). Returns
    ``(worst margin, its condition and detail, unproven intervals)``: the worst margin
    over the state conditions (mm or deg; ``>= 0`` passes), and how many intervals pass
    at both samples but not by the rate bound in between.
    """
    from planning.certify import pose_sequence_conditions

    x = np.asarray(x, dtype=float)
    worst, what, unproven = np.inf, "", 0
    for i in range(0, x.shape[0] - 1, motions_per_call):
        y = subdivided_nd(x[i : i + motions_per_call + 1], step_mm)
        rot = chart_rotations(problem.start.rotation, y[:, 3:], weight_mm_per_rad)
        res = pose_sequence_conditions(problem.scene, y[:, :3], rot, np.arange(y.shape[0]))
        c = min(res.conditions, key=lambda c: c.worst_margin)
        unproven += int(res.unproven_intervals.size)
        if c.worst_margin < worst:
            worst, what = float(c.worst_margin), f"{c.name}: {c.detail}"
    return worst, what, unproven
