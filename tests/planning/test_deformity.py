"""Deformity and mounting parameters <-> poses: golden cases and the algebra's properties."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planning.deformity import (
    DeformityParameters,
    MountingParameters,
    check_mounting,
    deformity_arrays,
    deformity_from_pose,
    lateral_sign,
    neutral_pose,
    poses_from_deformity,
)
from planning.errors import InvalidInputError, KinematicsError
from planning.pose import Pose, rotation_angle_rad
from planning.robot import default_geometry, rod_lengths_mm

GOLDEN = json.loads(
    (Path(__file__).resolve().parents[1] / "golden" / "deformity_cases.json").read_text()
)["cases"]
FIELDS = (
    "ap_angulation_deg",
    "ap_translation_mm",
    "lateral_angulation_deg",
    "lateral_translation_mm",
    "axial_rotation_deg",
    "axial_translation_mm",
)


def _pose(d: dict[str, list[float]]) -> Pose:
    return Pose(np.array(d["position_mm"], float), np.array(d["rotation"], float))


@pytest.mark.parametrize("case", GOLDEN, ids=[c["name"] for c in GOLDEN])
def test_golden_deformity_to_pose(case: dict) -> None:
    deformity = DeformityParameters(**case["deformity"])
    mounting = MountingParameters(**case["mounting"])
    start, goal = poses_from_deformity(
        deformity,
        mounting,
        side=case["side"],
        reference=case["reference"],
        goal=_pose(case["goal"]),
    )
    want = _pose(case["start"])
    np.testing.assert_allclose(start.position_mm, want.position_mm, atol=1e-9)
    np.testing.assert_allclose(start.rotation, want.rotation, atol=1e-12)
    # and from the start (strut-reading mode) the goal comes back
    _, back = poses_from_deformity(
        deformity, mounting, side=case["side"], reference=case["reference"], start=want
    )
    np.testing.assert_allclose(back.position_mm, goal.position_mm, atol=1e-9)
    np.testing.assert_allclose(back.rotation, goal.rotation, atol=1e-12)


@pytest.mark.parametrize("case", GOLDEN, ids=[c["name"] for c in GOLDEN])
def test_golden_pose_to_deformity(case: dict) -> None:
    got = deformity_from_pose(
        _pose(case["start"]),
        _pose(case["goal"]),
        MountingParameters(**case["mounting"]),
        side=case["side"],
        reference=case["reference"],
    )
    want = DeformityParameters(**case["deformity"])
    np.testing.assert_allclose(got.as_array(), want.as_array(), atol=1e-9)
    assert got.true_angulation_deg == pytest.approx(case["true_angulation_deg"], abs=1e-9)
    if case["true_angulation_deg"] > 0:
        assert got.plane_deg == pytest.approx(case["plane_deg"], abs=1e-9)


def test_labels_follow_the_signs() -> None:
    d = DeformityParameters(
        ap_angulation_deg=-10, ap_translation_mm=3, lateral_angulation_deg=-15,
        lateral_translation_mm=-2, axial_rotation_deg=5, axial_translation_mm=-12,
    )  # fmt: skip
    lab = d.labelled()
    assert lab["ap_angulation"] == {"value": 10.0, "label": "valgus"}
    assert lab["ap_translation"] == {"value": 3.0, "label": "medial"}
    assert lab["lateral_angulation"] == {"value": 15.0, "label": "procurvatum"}
    assert lab["lateral_translation"] == {"value": 2.0, "label": "posterior"}
    assert lab["axial_rotation"] == {"value": 5.0, "label": "internal"}
    assert lab["axial_translation"] == {"value": 12.0, "label": "short"}


def test_varus_tilts_the_distal_axis_toward_the_midline_on_either_side() -> None:
    # base frame: y anterior, z distal. Right limb: x = y x z points to the patient's
    # left = medial; left limb: x points laterally. Varus: distal end toward the midline.
    goal = neutral_pose(600.0)
    m = MountingParameters(axial_offset_mm=300.0)
    d = DeformityParameters(ap_angulation_deg=10.0)
    right, _ = poses_from_deformity(d, m, side="right", reference="proximal", goal=goal)
    left, _ = poses_from_deformity(d, m, side="left", reference="proximal", goal=goal)
    assert right.position_mm[0] > 40.0 and left.position_mm[0] < -40.0
    assert lateral_sign("right", "proximal") == -1.0 and lateral_sign("left", "proximal") == 1.0


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"ap_angulation_deg": 90.0}, "ap_angulation_deg = 90.0 deg"),
        ({"lateral_angulation_deg": -95.0}, "lateral_angulation_deg = -95.0 deg"),
        ({"axial_rotation_deg": 181.0}, "(-180, 180]"),
        ({"ap_translation_mm": float("nan")}, "must be finite"),
    ],
)
def test_impossible_deformities_are_refused_naming_field_and_limit(kwargs, words) -> None:
    with pytest.raises(InvalidInputError, match=words.replace("(", r"\(").replace("[", r"\[")):
        DeformityParameters(**kwargs)


def test_side_and_reference_are_checked() -> None:
    with pytest.raises(InvalidInputError, match="side must be"):
        lateral_sign("middle", "proximal")  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError, match="exactly one"):
        poses_from_deformity(
            DeformityParameters(), MountingParameters(), side="left", reference="distal"
        )


# ---------------------------------------------------------------- properties

angle = st.floats(-60.0, 60.0, allow_nan=False)
trans = st.floats(-40.0, 40.0, allow_nan=False)
rotation = st.floats(-170.0, 170.0, allow_nan=False)
deformities = st.builds(
    DeformityParameters,
    ap_angulation_deg=angle,
    ap_translation_mm=trans,
    lateral_angulation_deg=angle,
    lateral_translation_mm=trans,
    axial_rotation_deg=rotation,
    axial_translation_mm=trans,
)
mountings = st.builds(
    MountingParameters,
    ap_offset_mm=trans,
    lateral_offset_mm=trans,
    axial_offset_mm=st.floats(0.0, 600.0),
    rotary_offset_deg=st.floats(-180.0, 180.0),
)
sides = st.sampled_from(["left", "right"])
references = st.sampled_from(["proximal", "distal"])
goals = st.builds(
    lambda x, y, z, a, b, c: Pose.from_euler_deg([x, y, z], [a, b, c]),
    trans, trans, st.floats(400.0, 700.0), angle, angle, angle,
)  # fmt: skip


@settings(max_examples=120, deadline=None)
@given(deformities, mountings, sides, references, goals)
def test_deformity_to_pose_to_deformity_is_the_identity(d, m, side, ref, goal) -> None:
    start, _ = poses_from_deformity(d, m, side=side, reference=ref, goal=goal)
    back = deformity_from_pose(start, goal, m, side=side, reference=ref)
    np.testing.assert_allclose(back.as_array(), d.as_array(), atol=1e-8)


@settings(max_examples=120, deadline=None)
@given(mountings, sides, references, goals, goals)
def test_pose_to_deformity_to_pose_is_the_identity(m, side, ref, start, goal) -> None:
    # any pose whose fragment axis the two views can describe (tilt < 90 deg)
    rel = goal.rotation.T @ start.rotation if ref == "distal" else start.rotation @ goal.rotation.T
    assume(rel[2, 2] > 0.05)
    params = deformity_from_pose(start, goal, m, side=side, reference=ref)
    again, _ = poses_from_deformity(params, m, side=side, reference=ref, goal=goal)
    np.testing.assert_allclose(again.position_mm, start.position_mm, atol=1e-8)
    assert float(rotation_angle_rad(again.rotation, start.rotation)) < 1e-10
    # the strut-reading direction: from the start, the correction returns the goal
    _, corrected = poses_from_deformity(params, m, side=side, reference=ref, start=start)
    np.testing.assert_allclose(corrected.position_mm, goal.position_mm, atol=1e-8)
    assert float(rotation_angle_rad(corrected.rotation, goal.rotation)) < 1e-10


MIRROR = np.diag([-1.0, 1.0, 1.0])  # the sagittal plane of the ring frames (rotary offset 0)


@settings(max_examples=150, deadline=None)
@given(deformities, mountings, references, st.floats(400.0, 700.0))
def test_left_and_right_are_mirror_images(d, m, ref, h) -> None:
    # the same clinical entry on the other side is the mirror image through the sagittal
    # plane; the rotary offset (a turn about the axis) mirrors to its opposite
    goal = neutral_pose(h)
    right, _ = poses_from_deformity(d, m, side="right", reference=ref, goal=goal)
    m_left = MountingParameters(
        m.ap_offset_mm, m.lateral_offset_mm, m.axial_offset_mm, -m.rotary_offset_deg
    )
    left, _ = poses_from_deformity(d, m_left, side="left", reference=ref, goal=goal)
    np.testing.assert_allclose(left.position_mm, MIRROR @ right.position_mm, atol=1e-9)
    np.testing.assert_allclose(left.rotation, MIRROR @ right.rotation @ MIRROR, atol=1e-12)


@settings(max_examples=150, deadline=None)
@given(deformities, mountings, sides, references, goals, trans, trans, trans)
def test_moving_the_origin_changes_only_the_translation_by_r_minus_i_delta(
    d, m, side, ref, goal, dx, dy, dz
) -> None:
    # the same physical deformity described about an origin moved by delta (anatomical
    # axes): angles unchanged, t' = t + (R - I) delta, from x' = R x + t in both frames
    start, _ = poses_from_deformity(d, m, side=side, reference=ref, goal=goal)
    moved = MountingParameters(
        m.ap_offset_mm + dx, m.lateral_offset_mm + dy, m.axial_offset_mm + dz, m.rotary_offset_deg
    )
    d2 = deformity_from_pose(start, goal, moved, side=side, reference=ref)
    for name in ("ap_angulation_deg", "lateral_angulation_deg", "axial_rotation_deg"):
        assert getattr(d2, name) == pytest.approx(getattr(d, name), abs=1e-8)
    ell = lateral_sign(side, ref)
    from planning.deformity import deformity_transform

    big_d = deformity_transform(d, side, ref)
    delta_a = np.array([-ell * dx, dy, dz])  # medial offset is -l along x_A
    t_a = big_d[:3, 3] + (big_d[:3, :3] - np.eye(3)) @ delta_a
    want = np.array([-ell * t_a[0], t_a[1], t_a[2]])
    got = np.array([d2.ap_translation_mm, d2.lateral_translation_mm, d2.axial_translation_mm])
    np.testing.assert_allclose(got, want, atol=1e-8)


@settings(max_examples=100, deadline=None)
@given(deformities, sides, references, st.floats(400.0, 700.0))
def test_true_angulation_and_plane_follow_the_oblique_plane_relations(d, side, ref, h) -> None:
    goal = neutral_pose(h)
    m = MountingParameters(axial_offset_mm=h / 2)
    start, _ = poses_from_deformity(d, m, side=side, reference=ref, goal=goal)
    arr = deformity_arrays(
        start.position_mm[None], start.rotation[None], goal, m, side=side, reference=ref
    )
    t_ap = np.tan(np.radians(d.ap_angulation_deg))
    t_lat = np.tan(np.radians(d.lateral_angulation_deg))
    assert np.tan(np.radians(arr["true_angulation_deg"][0])) == pytest.approx(
        np.hypot(t_ap, t_lat), abs=1e-9
    )
    # the true angle is the angle between the two fragment axes
    r_rel = start.rotation if ref == "proximal" else start.rotation.T
    # (atan2 of the axis' sine and cosine: arccos(r_zz) loses all digits below ~1e-6 deg)
    axis_angle = np.degrees(np.arctan2(np.hypot(r_rel[0, 2], r_rel[1, 2]), r_rel[2, 2]))
    assert arr["true_angulation_deg"][0] == pytest.approx(axis_angle, abs=1e-7)
    assert d.true_angulation_deg == pytest.approx(arr["true_angulation_deg"][0], abs=1e-9)


def test_a_hinge_at_the_origin_keeps_the_corresponding_point_fixed() -> None:
    goal = neutral_pose(600.0)
    m = MountingParameters(ap_offset_mm=7.0, lateral_offset_mm=-4.0, axial_offset_mm=280.0)
    d = DeformityParameters(ap_angulation_deg=12.0, lateral_angulation_deg=-7.0)
    start, _ = poses_from_deformity(d, m, side="right", reference="proximal", goal=goal)
    origin = np.array([7.0, -4.0, 280.0])  # right limb: medial = +x, anterior = +y
    # the origin in the platform frame at the goal, carried to the start
    local = goal.rotation.T @ (origin - goal.position_mm)
    np.testing.assert_allclose(start.rotation @ local + start.position_mm, origin, atol=1e-9)


def test_remaining_deformity_is_batched_and_zero_at_the_goal() -> None:
    goal = neutral_pose(600.0)
    m = MountingParameters(axial_offset_mm=300.0)
    d = DeformityParameters(ap_angulation_deg=6.0, axial_translation_mm=-10.0)
    start, _ = poses_from_deformity(d, m, side="left", reference="proximal", goal=goal)
    arr = deformity_arrays(
        np.stack([start.position_mm, goal.position_mm]),
        np.stack([start.rotation, goal.rotation]),
        goal, m, side="left", reference="proximal",
    )  # fmt: skip
    assert arr["ap_angulation_deg"] == pytest.approx([6.0, 0.0], abs=1e-9)
    assert arr["axial_translation_mm"] == pytest.approx([-10.0, 0.0], abs=1e-9)


# ---------------------------------------------------------------- struts as mounted

PAPER_GOAL = neutral_pose(600.0)
PAPER_DEFORMITY = DeformityParameters(ap_angulation_deg=5.0, axial_translation_mm=-10.0)
PAPER_MOUNTING = MountingParameters(axial_offset_mm=300.0)


def _mounted_struts(d: DeformityParameters) -> np.ndarray:
    start, _ = poses_from_deformity(
        d, PAPER_MOUNTING, side="right", reference="proximal", goal=PAPER_GOAL
    )
    return rod_lengths_mm(default_geometry(), start.position_mm, start.rotation)[0]


def test_struts_that_match_the_radiographs_pass_the_check() -> None:
    check = check_mounting(
        default_geometry(), _mounted_struts(PAPER_DEFORMITY), PAPER_DEFORMITY, PAPER_MOUNTING,
        side="right", reference="proximal", goal=PAPER_GOAL,
    )  # fmt: skip
    assert check.within_tolerance
    assert check.position_error_mm < 1e-7 and check.rotation_error_deg < 1e-7
    assert "within the tolerance of 1 mm / 1 deg" in check.message()


def test_a_strut_mismatch_is_reported_in_clinical_terms() -> None:
    # the frame was really mounted on 8 deg of varus, the radiographs were read as 5 deg
    struts = _mounted_struts(DeformityParameters(ap_angulation_deg=8.0, axial_translation_mm=-10))
    check = check_mounting(
        default_geometry(), struts, PAPER_DEFORMITY, PAPER_MOUNTING,
        side="right", reference="proximal", goal=PAPER_GOAL,
    )  # fmt: skip
    assert not check.within_tolerance
    assert check.rotation_error_deg == pytest.approx(3.0, abs=1e-7)
    assert check.strut_deformity.ap_angulation_deg == pytest.approx(8.0, abs=1e-7)
    assert "BEYOND the tolerance" in check.message()
    # a looser tolerance accepts it
    loose = check_mounting(
        default_geometry(), struts, PAPER_DEFORMITY, PAPER_MOUNTING,
        side="right", reference="proximal", goal=PAPER_GOAL, tolerance_deg=5.0,
        tolerance_mm=50.0,
    )  # fmt: skip
    assert loose.within_tolerance


def test_struts_no_frame_can_have_raise() -> None:
    with pytest.raises(KinematicsError, match="did not converge"):
        check_mounting(
            default_geometry(), [10.0, 10.0, 10.0, 2000.0, 10.0, 10.0], PAPER_DEFORMITY,
            PAPER_MOUNTING, side="right", reference="proximal", goal=PAPER_GOAL,
        )  # fmt: skip
