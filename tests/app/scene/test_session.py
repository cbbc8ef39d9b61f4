"""A tab's scene on a real viser server (port 0) with headless protocol clients."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from scene_support import paper_case, wait_for
from viser import transforms as vtf

from app.scene.server import SceneServer
from app.scene.session import plot_data, set_value
from app.scene.source import MemoryPlanSource, StoredPlan
from app.scene.views import ROD_HIGHLIGHT, ROD_LIMIT, ROD_OK, ROD_WARN, HexapodView
from planning.pose import matrix_from_euler_deg
from planning.robot import forward_kinematics


def _node_names(session: Any) -> set[str]:
    return {n for n in session.scene._handle_from_node_name if n.startswith("/hexaplan")}


def test_a_tab_shows_the_paper_plan_with_every_part(headless: Any, robot_plan: dict) -> None:
    _, s = headless()
    assert s.plan_id == "robotplan0000"  # the newest finished plan, on connect
    names = _node_names(s)
    expected = {
        "/hexaplan/robot/base_ring",
        "/hexaplan/robot/platform",
        "/hexaplan/robot/platform/ring",
        "/hexaplan/spheres/sphere_1",
        "/hexaplan/workspace/lines",
        "/hexaplan/frames/start",
        "/hexaplan/frames/goal",
        "/hexaplan/tree/lines",
        "/hexaplan/raw_path/lines",
        "/hexaplan/path/lines",
        "/hexaplan/smoothed/lines",
    }
    expected |= {f"/hexaplan/robot/rod_{i}" for i in range(1, 7)}
    expected |= {f"/hexaplan/robot/base_joint_{i}" for i in range(1, 7)}
    expected |= {f"/hexaplan/robot/platform/joint_{i}" for i in range(1, 7)}
    assert expected <= names
    assert s.views["tree"].n_segments == len(robot_plan["edges_mm"]) > 0
    assert s.views["path"].n_segments == len(robot_plan["waypoints"]["position_mm"]) - 1
    assert "certified" in s.gui.summary.content and "passed" in s.gui.summary.content
    # the paper case has no bone and no fragment cylinder
    assert "bone" not in s.views and "fragment" not in s.views


def test_toggles_hide_and_show(headless: Any) -> None:
    _, s = headless()
    for key in ("tree", "path", "spheres", "robot", "workspace"):
        set_value(s.gui.show[key], False)
        assert s.views[key].frame.visible is False
        set_value(s.gui.show[key], True)
        assert s.views[key].frame.visible is True
    assert not any(label.visible for label in s.hexapod.labels)
    set_value(s.gui.show["labels"], True)
    assert all(label.visible for label in s.hexapod.labels)
    assert s.hexapod.labels[0].text.startswith("1: 607.4 mm · ")


def test_the_time_slider_puts_the_platform_where_the_trajectory_is(
    headless: Any, robot_plan: dict
) -> None:
    _, s = headless()
    traj = robot_plan["trajectory"]
    g = s.content.geometry
    for k in (0, 120, len(traj["t_s"]) - 1):
        set_value(s.gui.time, traj["t_s"][k])
        p_m = np.asarray(s.hexapod.platform.position)
        np.testing.assert_allclose(p_m * 1e3, traj["fk_position_mm"][k], atol=1e-4)
        r = vtf.SO3(np.asarray(s.hexapod.platform.wxyz)).as_matrix()
        np.testing.assert_allclose(r, matrix_from_euler_deg(traj["fk_euler_deg"][k]), atol=1e-6)
        # independently: Newton FK of the stored rod lengths lands on the drawn platform
        fk = forward_kinematics(g, traj["rod_lengths_mm"][k], [0.0, 0.0, 580.0])
        np.testing.assert_allclose(fk.position_mm[0], p_m * 1e3, atol=1e-3)
        # each rod cylinder spans its base joint to its platform joint, length = rod length
        top = fk.position_mm[0] + g.platform_joints_mm @ fk.rotation[0].T
        for i, rod in enumerate(s.hexapod.rods):
            axis = vtf.SO3(np.asarray(rod.wxyz)).as_matrix()[:, 2]
            end = (np.asarray(rod.position) + 0.5 * rod.height * axis) * 1e3
            np.testing.assert_allclose(end, top[i], atol=1e-3)
            assert abs(rod.height * 1e3 - traj["rod_lengths_mm"][k][i]) < 1e-3
    assert "rods [mm]" in s.gui.readout.content


def test_rod_colours_warn_near_a_length_limit(robot_plan: dict) -> None:
    tight = copy.deepcopy(paper_case())
    tight["robot"]["rod_length_max_mm"] = 712.0  # rod 4 starts at 706.5 mm: 5.5 mm to go
    past = copy.deepcopy(paper_case())
    past["robot"]["rod_length_max_mm"] = 705.0  # rod 4 starts past it
    src = MemoryPlanSource()
    src.add(StoredPlan("tight", "c-tight", tight, robot_plan))
    server = SceneServer(src, port=0)
    try:
        from scene_support import HeadlessClient

        client = HeadlessClient(server.port)
        wait_for(lambda: server.sessions)
        (s,) = server.sessions.values()
        set_value(s.gui.time, 0.0)
        assert s.hexapod.colours == [ROD_OK, ROD_OK, ROD_OK, ROD_WARN, ROD_OK, ROD_OK]
        assert tuple(s.hexapod.rods[3].color) == ROD_WARN
        set_value(s.gui.time, s.gui.time.max)  # at the goal all rods are 691.8 mm
        assert s.hexapod.colours == [ROD_OK] * 6
        assert tuple(s.hexapod.rods[3].color) == ROD_OK
        src.add(StoredPlan("past", "c-past", past, robot_plan))
        s.refresh(select_newest=True)
        assert s.plan_id == "past"
        assert s.hexapod.colours[3] == ROD_LIMIT
        client.close()
    finally:
        server.stop()


def test_two_tabs_get_independent_sessions(headless: Any, source: Any, fixator_plan: dict) -> None:
    _, a = headless()
    source.add(StoredPlan("fixplan", "paper0000", paper_case(), fixator_plan))
    _, b = headless()
    assert a is not b and a.gui.time is not b.gui.time
    assert (a.plan_id, b.plan_id) == ("robotplan0000", "fixplan")
    set_value(b.gui.time, 20.0)
    set_value(a.gui.time, 0.0)
    assert not np.allclose(a.hexapod.platform.position, b.hexapod.platform.position)
    np.testing.assert_allclose(np.asarray(a.hexapod.platform.position) * 1e3, [10, 10, 560])
    assert a.gui.fixator_folder.visible is False and b.gui.fixator_folder.visible is True
    set_value(a.gui.show["robot"], False)
    assert b.views["robot"].frame.visible is True


def test_fixator_playback_highlights_the_strut_being_turned(
    headless: Any, source: Any, fixator_plan: dict
) -> None:
    source.add(StoredPlan("fixplan", "paper0000", paper_case(), fixator_plan))
    _, s = headless()
    fx = s.content.fixator
    set_value(s.gui.day, 2)
    k = fx.step_of_day_end(2)
    assert s.gui.move.value == k
    np.testing.assert_allclose(
        np.asarray(s.hexapod.platform.position) * 1e3, fx.steps[k].position_mm, atol=1e-6
    )
    set_value(s.gui.move, 4.5)  # the 4th move of day 1, half done
    step = fx.steps[5]
    assert s.hexapod.colours[step.strut - 1] == ROD_HIGHLIGHT
    assert f"turning strut **{step.strut}**" in s.gui.strut_text.content
    assert f"**{step.strut}**" in s.gui.strut_text.content.split("order ")[1]
    assert s.gui.day.value == 1


def test_play_advances_the_slider_and_stops_at_the_end(headless: Any) -> None:
    _, s = headless()
    set_value(s.gui.time, s.gui.time.max - 0.2)
    s.play("trajectory")
    wait_for(lambda: s.playing is None, timeout_s=5.0)
    assert s.gui.time.value == s.gui.time.max
    np.testing.assert_allclose(
        np.asarray(s.hexapod.platform.position) * 1e3, [0, 0, 600], atol=1e-3
    )
    s.play("trajectory")  # from the end: starts again at 0
    wait_for(lambda: s.gui.time.value > 0.0)
    s.pause()
    assert s.playing is None


def test_remove_cleans_up_nodes_and_gui(headless: Any) -> None:
    _, s = headless()
    assert _node_names(s)
    gui_before = len(s.target.gui._container_handle_from_uuid)
    s.remove()
    assert _node_names(s) == set()
    assert len(s.target.gui._container_handle_from_uuid) < gui_before
    assert s.views == {} and s.content is None


def test_the_plots_cursor_is_a_vertical_line_at_the_current_time() -> None:
    t = np.linspace(0.0, 10.0, 101)
    y = np.stack([t + i for i in range(6)], axis=1)
    cols = plot_data(t, y, 3.33, lo=-1.0, hi=20.0)
    x, now = cols[0], cols[-1]
    assert len(cols) == 8 and np.all(np.diff(x) >= 0)
    (spike,) = np.flatnonzero(now == 20.0)
    assert x[spike] == x[spike - 1] == x[spike + 1] == 3.33
    assert np.all(now[np.arange(len(now)) != spike] == -1.0)
    np.testing.assert_allclose(cols[1][spike], 3.33)


def test_warning_margin_follows_the_rod_range() -> None:
    from app.scene.views import rod_colour, rod_margins_mm, warning_margin_mm
    from planning.robot import default_geometry

    g = default_geometry()
    assert warning_margin_mm(g) == 0.05 * (800.0 - 569.0)
    m = rod_margins_mm(g, [569.0, 580.0, 700.0, 795.0, 800.5, 684.5])
    np.testing.assert_allclose(m, [0.0, 11.0, 100.0, 5.0, -0.5, 115.5])
    assert [rod_colour(v, warning_margin_mm(g)) for v in m] == [
        ROD_LIMIT,
        ROD_WARN,
        ROD_OK,
        ROD_WARN,
        ROD_LIMIT,
        ROD_OK,
    ]
    assert HexapodView.rod_colours  # the view colours rods with the same function


def test_a_tab_follows_newly_finished_plans_unless_told_not_to(
    headless: Any, source: Any, robot_plan: dict
) -> None:
    _, a = headless()
    _, b = headless()
    set_value(b.gui.follow, False)
    source.add(StoredPlan("newer", "paper0000", paper_case(), robot_plan))
    wait_for(lambda: a.plan_id == "newer", timeout_s=10.0)
    assert b.plan_id == "robotplan0000"
    assert len(a.gui.plan.options) == 2
