"""The certificate's vectorised sequence judge against a motion-by-motion reference.

:func:`planning.certify._judge_sequences` judges many sampled motions at once (the fixator's
order search asks it about a session's 192 one-strut moves). The reference below is the
judge as it was written one motion at a time (before the batching), kept here as the
oracle: every condition's verdict, worst margin, time and detail, the largest step and the
unproven intervals must be the same to the last bit, for random segmentations of random
samples with NaN margins, invalid samples, components that see nothing (``inf``), the
hinge and bone (contact) rules and components judged at the samples only.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from motion_paths import paper_problem
from scipy.spatial.transform import Rotation

from planning.certify import (
    CONTACT_TOLERANCE_MM,
    STATE_CONDITIONS,
    STATE_UNITS,
    ConditionResult,
    SequenceConditions,
    _Component,
    _judge_sequences,
    _state_components,
    _worst,
    body_radius_mm,
)
from planning.pose import rotation_angle_rad
from planning.scene import BoneCylinder, FragmentCylinder, Scene, Sphere
from planning.units import FloatArray, deg_from_rad


def _reference(
    scene: Scene,
    comps: dict[str, list[_Component]],
    pos: FloatArray,
    rot: FloatArray,
    t: FloatArray,
    ok: np.ndarray,
) -> SequenceConditions:
    """One motion, the loop as it was written before the batching."""
    g = scene.geometry
    n = pos.shape[0]
    out: list[ConditionResult] = []
    rho = body_radius_mm(scene)
    dp = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    dth = rotation_angle_rad(rot[:-1], rot[1:])
    delta = dp + rho * dth
    with np.errstate(invalid="ignore"):
        max_step = float(np.nanmax(delta)) if n > 1 and not np.all(np.isnan(delta)) else 0.0
    if n > 1 and np.all(np.isnan(delta)):
        max_step = float("nan")
    l_min = max(float(np.min(g.rod_length_limits_mm[0])) - max_step, 1e-9)
    t_mid = 0.5 * (t[:-1] + t[1:])
    unproven = np.zeros(max(n - 1, 0), dtype=bool)
    for name in STATE_CONDITIONS:
        unit = STATE_UNITS[name]
        worst: ConditionResult | None = None
        for c in comps[name]:
            m = np.where(ok, c.margin, -np.inf)
            res = _worst(name, m, t, unit, c.label)
            if c.rate != "none" and n >= 2:
                step = dp + c.rho_mm * dth
                if c.rate == "hinge":
                    drop = deg_from_rad(step / l_min + dth)
                else:
                    drop = c.lip * step + c.taper * dp
                with np.errstate(invalid="ignore"):
                    between = np.where(
                        np.isinf(m[:-1]) & np.isinf(m[1:]) & (m[:-1] > 0),
                        np.inf,
                        0.5 * (m[:-1] + m[1:] - drop),
                    )
                if name == "bone_clearance":
                    contact = np.minimum(m[:-1], m[1:]) <= CONTACT_TOLERANCE_MM
                    between = np.where(contact, np.inf, between)
                unproven |= (between < 0.0) & (m[:-1] >= 0.0) & (m[1:] >= 0.0)
                label = f"{c.label}, between samples" if c.label else "between samples"
                interval = _worst(name, between, t_mid, unit, label)
                if interval.worst_margin < res.worst_margin:
                    res = interval
            if worst is None or res.worst_margin < worst.worst_margin:
                worst = res
        if worst is None:
            worst = ConditionResult(name, True, float("inf"), unit, float(t[0]), "nothing to check")
        out.append(worst)
    return SequenceConditions(tuple(out), max_step, np.flatnonzero(unproven))


def _same(a: SequenceConditions, b: SequenceConditions) -> None:
    for x, y in zip(a.conditions, b.conditions, strict=True):
        assert (x.name, x.passed, x.unit, x.detail) == (y.name, y.passed, y.unit, y.detail)
        assert x.worst_margin == y.worst_margin
        assert x.at_t_s == y.at_t_s
    assert a.max_point_step_mm == b.max_point_step_mm or (
        np.isnan(a.max_point_step_mm) and np.isnan(b.max_point_step_mm)
    )
    assert np.array_equal(a.unproven_intervals, b.unproven_intervals)


SCENE = dataclasses.replace(
    paper_problem().scene,
    spheres=(Sphere(np.array([4.0, 3.0, 575.0]), 6.0, "nerve"),),
    bone=BoneCylinder(np.array([0.0, 0.0]), 9.0, 601.0, 700.0),
    fragment=FragmentCylinder(radius_mm=9.0, length_mm=30.0),
    dock_points_mm=(np.array([0.0, 0.0, 600.0]),),
)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    lengths=st.lists(st.integers(1, 7), min_size=1, max_size=8),
    spoil=st.sampled_from(["none", "nan", "invalid", "inf", "ties", "nan_pose"]),
)
def test_batched_judge_equals_the_motion_by_motion_reference(
    seed: int, lengths: list[int], spoil: str
) -> None:
    rng = np.random.default_rng(seed)
    n = sum(lengths)
    pos = np.array([0.0, 0.0, 592.0]) + rng.normal(0.0, 5.0, (n, 3))
    rot = Rotation.from_rotvec(rng.normal(0.0, 0.08, (n, 3))).as_matrix()
    t = rng.random(n).cumsum()
    ok = np.ones(n, dtype=bool)
    comps = _state_components(SCENE, pos, rot, 10.0)
    # a component judged at the samples only, and one that sees nothing
    comps["workspace"].append(_Component("sampled only", rng.normal(1.0, 1.0, n), rate="none"))
    comps["ring_clearance"].append(_Component("far", np.full(n, np.inf)))
    if spoil == "nan":
        c = comps["obstacle_clearance"][0]
        m = c.margin.copy()
        m[rng.integers(n, size=2)] = np.nan
        comps["obstacle_clearance"][0] = dataclasses.replace(c, margin=m)
    elif spoil == "invalid":
        ok[rng.integers(n, size=2)] = False
    elif spoil == "inf":
        c = comps["bone_clearance"][0]
        m = c.margin.copy()
        m[rng.random(n) < 0.5] = np.inf
        comps["bone_clearance"][0] = dataclasses.replace(c, margin=m)
    elif spoil == "ties":  # equal worst values: the first occurrence wins
        for name in ("rod_length", "rod_rod_gap"):
            c = comps[name][0]
            comps[name][0] = dataclasses.replace(c, margin=np.round(c.margin, 0))
    elif spoil == "nan_pose":  # failed forward kinematics: NaN steps
        pos[rng.integers(n, size=max(1, n // 3))] = np.nan
    starts = np.cumsum([0, *lengths[:-1]])
    got = _judge_sequences(SCENE, comps, pos, rot, t, ok, starts)
    assert len(got) == len(lengths)
    for a, k, res in zip(starts, lengths, got, strict=True):
        sl = slice(a, a + k)
        part = {
            name: [dataclasses.replace(c, margin=c.margin[sl]) for c in comps[name]]
            for name in STATE_CONDITIONS
        }
        _same(res, _reference(SCENE, part, pos[sl], rot[sl], t[sl], ok[sl]))


def test_a_failure_stays_in_its_motion() -> None:
    """A sphere hit between the last sample of one motion and the first of the next is
    not an interval of either: the batch does not bridge motions."""
    n = 4
    pos = np.array([[0.0, 0.0, 590.0]] * n)
    pos[2:] += np.array([30.0, 0.0, 0.0])
    rot = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
    comps = _state_components(SCENE, pos, rot, 10.0)
    both = _judge_sequences(
        SCENE, comps, pos, rot, np.arange(4.0), np.ones(n, bool), np.array([0, 2])
    )
    whole = _judge_sequences(
        SCENE, comps, pos, rot, np.arange(4.0), np.ones(n, bool), np.array([0])
    )
    assert both[0].max_point_step_mm == 0.0 and both[1].max_point_step_mm == 0.0
    assert whole[0].max_point_step_mm > 29.0
