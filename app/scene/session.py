"""One browser tab's scene: its GUI, its views, its playback (:class:`SceneSession`).

Built in ``server.on_client_connect`` on that client's ``scene`` / ``gui``, so two
tabs on two cases never disturb each other. On connect a tab shows the newest
finished plan; the case and plan dropdowns (and *Refresh*) choose another. The
session only reads stored plans: nothing is planned in a viser callback.

Playback: one slider drives everything. The time slider (s; mm along the path
for an untimed plan) sets the platform, the rods, their colours, the labels and
the plots' cursor; *Play* advances that slider (the server's playback thread calls
:meth:`SceneSession.tick`), *Pause* stops it. For a fixator prescription the
*move* slider does the same strut by strut (the *day* slider jumps to the end of
a day), the strut being turned highlighted. Every frame is set inside
``atomic()``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh
import viser
import viser.uplot

from app.scene.adapters import m_from_mm, wxyz_from_matrix
from app.scene.content import FixatorMotion, PlanContent, RobotState, plan_content
from app.scene.source import Entry, PlanSource
from app.scene.views import (
    FRAGMENT_COLOUR,
    HexapodView,
    LinesView,
    NodeGroup,
    SolidView,
    SpheresView,
    box_edges_mm,
)

log = logging.getLogger("hexaplan.scene")

ROOT = "/hexaplan"
ROBOT_CAMERA_M = ((0.95, -0.95, 0.8), (0.0, 0.0, 0.3))
"""Camera position and look-at point (viewer metres) with the whole robot in view."""
NO_ENTRY = "(none)"
PLOT_POINTS = 240
"""Samples per plot curve (the stored trajectory is decimated for the GUI)."""
PLOT_INTERVAL_S = 0.25
"""The plots' cursor is resent at most this often while playing (always when paused)."""
NO_ZOOM: viser.uplot.Cursor = {"drag": {"setScale": False, "x": False, "y": False}}
"""The plots' time axis is the whole motion: no drag-to-zoom."""
ROD_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")

SHOW = {
    "robot": ("Robot", True),
    "fragment": ("Fragment", True),
    "bone": ("Bone", True),
    "spheres": ("Keep-out spheres", True),
    "shells": ("Safety shells", True),
    "workspace": ("Workspace box", True),
    "frames": ("Start / goal frames", True),
    "tree": ("Planner tree", False),
    "raw": ("Raw path", False),
    "path": ("Post-processed path", True),
    "smoothed": ("Smoothed path", True),
    "labels": ("Rod lengths + hinges", False),
}
"""Toggle key -> (checkbox label, initially shown)."""

MeshLoader = Callable[[dict[str, Any]], trimesh.Trimesh | None]
"""A case part's JSON (``fragment`` / ``bone_cylinder``) to its uploaded mesh, if any."""


@dataclass
class SceneGui:
    """Every GUI handle of one session."""

    case: viser.GuiDropdownHandle[str]
    plan: viser.GuiDropdownHandle[str]
    refresh: viser.GuiButtonHandle
    follow: viser.GuiCheckboxHandle
    summary: viser.GuiMarkdownHandle
    play: viser.GuiButtonHandle
    pause: viser.GuiButtonHandle
    time: viser.GuiSliderHandle[float]
    speed: viser.GuiSliderHandle[float]
    readout: viser.GuiMarkdownHandle
    show: dict[str, viser.GuiCheckboxHandle]
    lengths_plot: viser.GuiUplotHandle
    velocity_plot: viser.GuiUplotHandle
    fixator_folder: viser.GuiFolderHandle
    day: viser.GuiSliderHandle[int]
    move: viser.GuiSliderHandle[float]
    strut_play: viser.GuiButtonHandle
    strut_text: viser.GuiMarkdownHandle
    containers: list[Any] = field(default_factory=list)


def set_value(handle: Any, value: Any) -> None:
    """``handle.value = value`` (viser's asymmetric property, which mypy reads as read-only)."""
    handle.value = value


def _plot_series(label: str) -> tuple[viser.uplot.Series, ...]:
    return (
        viser.uplot.Series(label="t [s]"),
        *(
            viser.uplot.Series(
                label=f"{label} {i + 1}",
                stroke=ROD_COLOURS[i],
                width=1.5,
                points={"show": False},
            )
            for i in range(6)
        ),
        viser.uplot.Series(label="now", stroke="#000000", width=2, points={"show": False}),
    )


def plot_data(
    t_s: np.ndarray, y: np.ndarray, t_now: float, lo: float, hi: float
) -> tuple[np.ndarray, ...]:
    """uPlot columns: ``t``, six curves, and a *now* curve that spikes at ``t_now``.

    The curves are decimated to :data:`PLOT_POINTS`; three points at ``t_now`` are
    inserted (curves interpolated there) so the *now* curve, which runs along
    ``lo`` elsewhere, draws a vertical line from ``lo`` to ``hi`` at the current time.
    """
    idx = np.unique(np.linspace(0, len(t_s) - 1, min(len(t_s), PLOT_POINTS)).astype(int))
    t, ys = t_s[idx], y[idx]
    t_now = float(np.clip(t_now, t[0], t[-1]))
    k = int(np.searchsorted(t, t_now))
    at = np.array([np.interp(t_now, t_s, y[:, j]) for j in range(y.shape[1])])
    t2 = np.concatenate([t[:k], [t_now] * 3, t[k:]])
    y2 = np.concatenate([ys[:k], np.tile(at, (3, 1)), ys[k:]])
    now = np.full(len(t2), lo)
    now[k + 1] = hi
    return (t2, *(y2[:, j] for j in range(y.shape[1])), now)


class SceneSession:
    """The scene, GUI and playback of one client (browser tab).

    Parameters
    ----------
    target : viser.ClientHandle or viser.ViserServer
        Whose ``scene`` / ``gui`` / ``atomic()`` to use (a client: one tab).
    source : PlanSource
        Where cases and finished plans are read.
    mesh_loader : MeshLoader, optional
        Uploaded meshes for the case's fragment / bone (``None``: cylinders).
    """

    def __init__(
        self,
        target: viser.ClientHandle | viser.ViserServer,
        source: PlanSource,
        mesh_loader: MeshLoader | None = None,
    ) -> None:
        self.target = target
        self.scene = target.scene
        self.source = source
        self.mesh_loader = mesh_loader
        self.lock = threading.RLock()
        self.content: PlanContent | None = None
        self.views: dict[str, NodeGroup] = {}
        self.hexapod: HexapodView | None = None
        self.fragment: SolidView | None = None
        self.playing: str | None = None  # "trajectory" | "fixator"
        self.plan_id: str | None = None
        self._case_ids: dict[str, str] = {}
        self._plan_ids: dict[str, str] = {}
        self._syncing = False
        self._newest_seen: str | None = None
        self._last_plot = 0.0
        self.frames_rendered = 0
        self.gui = self._build_gui()
        self.refresh(select_newest=True)

    # --- GUI -------------------------------------------------------------------------------

    def _build_gui(self) -> SceneGui:
        gui = self.target.gui
        containers: list[Any] = []
        folder = gui.add_folder("Case and plan")
        containers.append(folder)
        with folder:
            case = gui.add_dropdown("Case", (NO_ENTRY,))
            plan = gui.add_dropdown("Plan", (NO_ENTRY,))
            refresh = gui.add_button("Refresh lists", icon=viser.Icon.REFRESH)
            follow = gui.add_checkbox(
                "Follow new plans", True, hint="show each newly finished plan when it appears"
            )
            view = gui.add_button_group("View", ("Robot", "Fragment"))
            summary = gui.add_markdown("No finished plan yet.")
        folder = gui.add_folder("Playback")
        containers.append(folder)
        with folder:
            play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY)
            pause = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE)
            t = gui.add_slider("Time [s]", min=0.0, max=1.0, step=0.01, initial_value=0.0)
            speed = gui.add_slider("Speed [x]", min=0.5, max=50.0, step=0.5, initial_value=5.0)
            readout = gui.add_markdown("")
        folder = gui.add_folder("Show", expand_by_default=False)
        containers.append(folder)
        with folder:
            show = {k: gui.add_checkbox(label, v) for k, (label, v) in SHOW.items()}
        folder = gui.add_folder("Rod plots")
        containers.append(folder)
        zero = np.zeros(2)
        with folder:
            lengths_plot = gui.add_uplot(
                (np.array([0.0, 1.0]), *(zero,) * 7),
                _plot_series("rod"),
                title="Rod lengths [mm]",
                aspect=1.6,
                cursor=NO_ZOOM,
            )
            velocity_plot = gui.add_uplot(
                (np.array([0.0, 1.0]), *(zero,) * 7),
                _plot_series("rod"),
                title="Rod velocities [mm/s]",
                aspect=1.6,
                cursor=NO_ZOOM,
            )
        fixator_folder = gui.add_folder("Fixator prescription", visible=False)
        containers.append(fixator_folder)
        with fixator_folder:
            day = gui.add_slider("Day", min=0, max=1, step=1, initial_value=0)
            move = gui.add_slider("Strut move", min=0.0, max=1.0, step=0.05, initial_value=0.0)
            strut_play = gui.add_button("Play strut by strut", icon=viser.Icon.PLAYER_PLAY)
            strut_text = gui.add_markdown("")
        g = SceneGui(
            case=case,
            plan=plan,
            refresh=refresh,
            follow=follow,
            summary=summary,
            play=play,
            pause=pause,
            time=t,
            speed=speed,
            readout=readout,
            show=show,
            lengths_plot=lengths_plot,
            velocity_plot=velocity_plot,
            fixator_folder=fixator_folder,
            day=day,
            move=move,
            strut_play=strut_play,
            strut_text=strut_text,
            containers=containers,
        )
        case.on_update(lambda _: self._on_case())
        plan.on_update(lambda _: self._on_plan())
        refresh.on_click(lambda _: self.refresh(select_newest=False))
        view.on_click(lambda event: self.look(str(event.target.value)))
        play.on_click(lambda _: self.play("trajectory"))
        pause.on_click(lambda _: self.pause())
        strut_play.on_click(lambda _: self.play("fixator"))
        t.on_update(lambda _: self._on_time())
        day.on_update(lambda _: self._on_day())
        move.on_update(lambda _: self._on_move())
        for key, box in show.items():
            box.on_update(self._visibility_callback(key))
        return g

    def _visibility_callback(self, key: str) -> Callable[[Any], None]:
        return lambda _: self._apply_visibility(key)

    def _on_time(self) -> None:
        self.show_time(float(self.gui.time.value))

    def _on_move(self) -> None:
        self.show_move(float(self.gui.move.value))

    def look(self, what: str) -> None:
        """Point this tab's camera at the whole robot or at the fragment's workspace."""
        camera = getattr(self.target, "camera", None)
        if camera is None or self.content is None:
            return
        box = self.content.problem.scene.workspace
        if what == "Fragment":
            centre = m_from_mm((box.low_mm + box.high_mm) / 2.0)
            size = float(m_from_mm(np.max(box.high_mm - box.low_mm)))
            camera.position = tuple(centre + np.array([2.0, -2.6, 1.5]) * size)
            camera.look_at = tuple(centre)
        else:
            camera.position, camera.look_at = ROBOT_CAMERA_M
        camera.up_direction = (0.0, 0.0, 1.0)

    # --- choosing a plan ---------------------------------------------------------------------

    def follow(self, newest_id: str | None) -> None:
        """Show a newly finished plan (``newest_id``) if *Follow new plans* is on.

        Called by the server's thread when the newest plan changes; a plan chosen by
        hand stays until a newer one finishes.
        """
        if newest_id is None or newest_id == self._newest_seen:
            return
        self._newest_seen = newest_id
        if self.gui.follow.value and newest_id != self.plan_id:
            self.refresh(select_newest=True)

    def refresh(self, select_newest: bool) -> None:
        """Re-read the case list; with ``select_newest`` show the newest finished plan."""
        with self.lock:
            cases = self.source.cases()
            self._case_ids = {e.label: e.id for e in cases}
            newest = self.source.newest_plan() if select_newest else None
            if newest is not None:
                self._newest_seen = newest.id
            current = self.gui.case.value
            self._syncing = True
            try:
                self.gui.case.options = tuple(self._case_ids) or (NO_ENTRY,)
                if newest is not None:
                    label = next((e.label for e in cases if e.id == newest.case_id), None)
                    if label is not None:
                        set_value(self.gui.case, label)
                elif current in self._case_ids:
                    set_value(self.gui.case, current)
            finally:
                self._syncing = False
            self._fill_plans(prefer=newest.id if newest else self.plan_id)

    def _fill_plans(self, prefer: str | None) -> None:
        case_id = self._case_ids.get(self.gui.case.value)
        plans: list[Entry] = self.source.plans(case_id) if case_id else []
        self._plan_ids = {e.label: e.id for e in plans}
        self._syncing = True
        try:
            self.gui.plan.options = tuple(self._plan_ids) or (NO_ENTRY,)
            label = next((e.label for e in plans if e.id == prefer), None)
            if label is None and plans:
                label = plans[0].label
            if label is not None:
                set_value(self.gui.plan, label)
        finally:
            self._syncing = False
        plan_id = self._plan_ids.get(self.gui.plan.value)
        if plan_id is not None and plan_id != self.plan_id:
            self.load(plan_id)

    def _on_case(self) -> None:
        if not self._syncing:
            with self.lock:
                self._fill_plans(prefer=None)

    def _on_plan(self) -> None:
        if not self._syncing:
            plan_id = self._plan_ids.get(self.gui.plan.value)
            if plan_id is not None:
                self.load(plan_id)

    def load(self, plan_id: str) -> bool:
        """Show a stored plan (``False``, and a message, if it cannot be read)."""
        with self.lock:
            self.pause()
            stored = self.source.load(plan_id)
            if stored is None:
                self.gui.summary.content = f"Plan {plan_id[:8]} is not available."
                return False
            try:
                content = plan_content(stored.case_data, stored.result)
            except Exception as err:  # a stale or foreign record: say so, keep the old view
                log.warning("plan %s cannot be shown: %s", plan_id, err)
                self.gui.summary.content = f"Plan {plan_id[:8]} cannot be shown: {err}"
                return False
            self._clear_views()
            self.content, self.plan_id = content, plan_id
            self._build_views(content)
            self._setup_playback(content)
            self.gui.summary.content = summary_markdown(content)
            for key in SHOW:
                self._apply_visibility(key)
            self.show_time(0.0, force_plot=True)
            return True

    # --- views -------------------------------------------------------------------------------

    def _clear_views(self) -> None:
        for view in reversed(self.views.values()):
            view.remove()
        self.views.clear()
        self.hexapod = None
        self.fragment = None

    def _mesh(self, part: dict[str, Any] | None) -> trimesh.Trimesh | None:
        if part is None or self.mesh_loader is None:
            return None
        return self.mesh_loader(part)

    def _build_views(self, c: PlanContent) -> None:
        sc, case, scene = self.scene, c.case, c.problem.scene
        with self.target.atomic():
            self.views["root"] = NodeGroup(sc, ROOT)
            obstacles = case.obstacles
            self.views["spheres"] = SpheresView(
                sc,
                f"{ROOT}/spheres",
                [o.center_mm for o in obstacles],
                [o.radius_mm for o in obstacles],
                [o.safety_margin_mm for o in obstacles],
            )
            box = scene.workspace
            self.views["workspace"] = LinesView(
                sc, f"{ROOT}/workspace", box_edges_mm(box.low_mm, box.high_mm), (90, 90, 90)
            )
            frames = NodeGroup(sc, f"{ROOT}/frames")
            for name, pose in (("start", c.problem.start), ("goal", c.problem.goal)):
                frames._own(
                    sc.add_frame(
                        f"{frames.root}/{name}",
                        axes_length=0.015,
                        axes_radius=0.0008,
                        origin_radius=0.0015,
                        position=tuple(m_from_mm(pose.position_mm)),
                        wxyz=tuple(wxyz_from_matrix(pose.rotation)),
                    )
                )
            self.views["frames"] = frames
            self.views["tree"] = LinesView(
                sc, f"{ROOT}/tree", c.edges_mm, (160, 160, 160), thickness_px=1.0
            )
            self.views["raw"] = LinesView(sc, f"{ROOT}/raw_path", c.raw_path_mm, (230, 120, 0))
            self.views["path"] = LinesView(
                sc, f"{ROOT}/path", c.path_mm, (0, 90, 200), thickness_px=3.0
            )
            self.views["smoothed"] = LinesView(
                sc, f"{ROOT}/smoothed", c.smoothed_mm, (0, 170, 80), thickness_px=3.0
            )
            if case.bone_cylinder is not None:
                b = case.bone_cylinder
                self.views["bone"] = SolidView(
                    sc,
                    f"{ROOT}/bone",
                    radius_mm=b.radius_mm,
                    z_min_mm=b.z_min_mm,
                    z_max_mm=b.z_max_mm,
                    center_xy_mm=b.center_xy_mm,
                    shell_mm=b.safety_distance_mm,
                    mesh=self._mesh(b.model_dump()),
                )
            if case.fragment is not None:
                f = case.fragment
                self.fragment = SolidView(
                    sc,
                    f"{ROOT}/fragment",
                    radius_mm=f.radius_mm,
                    z_min_mm=-f.length_mm,
                    z_max_mm=0.0,
                    shell_mm=f.safety_distance_mm,
                    color=FRAGMENT_COLOUR,
                    mesh=self._mesh(f.model_dump()),
                )
                self.views["fragment"] = self.fragment
            self.hexapod = HexapodView(sc, f"{ROOT}/robot", c.geometry)
            self.views["robot"] = self.hexapod

    def _apply_visibility(self, key: str) -> None:
        on = bool(self.gui.show[key].value)
        with self.lock, self.target.atomic():
            if key == "labels":
                if self.hexapod is not None:
                    self.hexapod.labels_visible = on
            elif key == "shells":
                spheres = self.views.get("spheres")
                if isinstance(spheres, SpheresView):
                    spheres.shells_visible = on and bool(self.gui.show["spheres"].value)
                for k in ("bone", "fragment"):
                    v = self.views.get(k)
                    if isinstance(v, SolidView) and v.shell is not None:
                        v.shell.visible = on and bool(self.gui.show[k].value)
            elif key in self.views:
                self.views[key].visible = on
                if key in ("spheres", "bone", "fragment"):
                    self._apply_visibility("shells")

    # --- playback ----------------------------------------------------------------------------

    def _setup_playback(self, c: PlanContent) -> None:
        m = c.motion
        self._syncing = True
        try:
            set_value(self.gui.time, 0.0)
            self.gui.time.max = max(m.end, 1e-3)
            self.gui.time.step = max(m.end / 2000.0, 1e-3)
            self.gui.time.label = f"Time [{m.unit}]" if m.unit == "s" else f"Along path [{m.unit}]"
            fx = c.fixator
            self.gui.fixator_folder.visible = fx is not None
            if fx is not None:
                self.gui.day.max = max(fx.days[-1], 1)
                set_value(self.gui.day, 0)
                self.gui.move.max = max(fx.end, 1.0)
                set_value(self.gui.move, 0.0)
        finally:
            self._syncing = False
        self._setup_plots(c)

    def _setup_plots(self, c: PlanContent) -> None:
        m = c.motion
        self._plot_t = m.t_s if hasattr(m, "t_s") else None
        if self._plot_t is None:
            for p in (self.gui.lengths_plot, self.gui.velocity_plot):
                p.visible = False
            return
        self._plot_lengths = m.rod_lengths_mm  # type: ignore[union-attr]
        self._plot_velocities = m.rod_velocities_mm_s  # type: ignore[union-attr]
        g = c.geometry
        lo_l = float(min(self._plot_lengths.min(), g.rod_length_min_mm + 0.0)) - 1.0
        hi_l = float(self._plot_lengths.max()) + 1.0
        vmax = float(np.abs(self._plot_velocities).max()) or 1.0
        self._plot_ranges = ((lo_l, hi_l), (-1.05 * vmax, 1.05 * vmax))
        for p, (lo, hi) in zip(
            (self.gui.lengths_plot, self.gui.velocity_plot), self._plot_ranges, strict=True
        ):
            p.visible = True
            p.scales = {
                "x": viser.uplot.Scale(time=False, auto=False, range=(0.0, m.end)),
                "y": viser.uplot.Scale(auto=False, range=(lo, hi)),
            }

    def _update_plots(self, t_s: float) -> None:
        if self._plot_t is None:
            return
        for p, y, (lo, hi) in zip(
            (self.gui.lengths_plot, self.gui.velocity_plot),
            (self._plot_lengths, self._plot_velocities),
            self._plot_ranges,
            strict=True,
        ):
            p.data = plot_data(self._plot_t, y, t_s, lo, hi)
        self._last_plot = time.monotonic()

    def _render(self, state: RobotState, highlight: int | None = None) -> None:
        assert self.hexapod is not None
        with self.target.atomic():
            self.hexapod.update(state, highlight)
            if self.fragment is not None:
                self.fragment.update(state.position_mm, state.rotation)
        self.frames_rendered += 1

    def show_time(self, t: float, force_plot: bool = False) -> RobotState | None:
        """Put the robot where the motion is at ``t`` (s, or mm for an untimed path)."""
        with self.lock:
            if self.content is None or self.hexapod is None:
                return None
            state = self.content.motion.state_at(t)
            with self.target.atomic():  # slider, robot, readout and cursor in one frame
                self._render(state)
                due = time.monotonic() - self._last_plot >= PLOT_INTERVAL_S
                if force_plot or self.playing is None or due:  # text and plots: ~4 Hz
                    self.gui.readout.content = readout_markdown(t, self.content.motion.unit, state)
                    self._update_plots(t)
            return state

    def _on_day(self) -> None:
        if self._syncing or self.content is None or self.content.fixator is None:
            return
        x = float(self.content.fixator.step_of_day_end(int(self.gui.day.value)))
        set_value(self.gui.move, x)  # drives show_move

    def show_move(self, x: float) -> RobotState | None:
        """Put the robot at fixator step ``x`` (fractional: a strut part-way turned)."""
        with self.lock:
            c = self.content
            if c is None or c.fixator is None or self.hexapod is None:
                return None
            fx = c.fixator
            k, f = fx.step_at(x)
            state = fx.state_at(x)
            step = fx.steps[k]
            with self.target.atomic():
                self._render(state, highlight=step.strut)
                self.gui.strut_text.content = strut_markdown(fx, k, f)
            if not self._syncing and int(self.gui.day.value) != step.day:
                self._syncing = True
                try:
                    set_value(self.gui.day, step.day)
                finally:
                    self._syncing = False
            return state

    def play(self, what: str) -> None:
        """Start playing ``"trajectory"`` or ``"fixator"`` (from the slider's position)."""
        with self.lock:
            if self.content is None or (what == "fixator" and self.content.fixator is None):
                return
            if what == "trajectory" and self.gui.time.value >= self.gui.time.max - 1e-9:
                set_value(self.gui.time, 0.0)
            if what == "fixator" and self.gui.move.value >= self.gui.move.max - 1e-9:
                set_value(self.gui.move, 0.0)
            self.playing = what

    def pause(self) -> None:
        with self.lock:
            was = self.playing
            self.playing = None
            if was == "trajectory":
                self.show_time(float(self.gui.time.value), force_plot=True)

    def tick(self, dt_s: float) -> None:
        """Advance playback by ``dt_s`` of wall time (the server's playback thread)."""
        with self.lock, self.target.atomic():
            if self.playing == "trajectory":
                speed = float(self.gui.speed.value)
                if self.content is not None and self.content.motion.unit == "mm":
                    speed *= 0.5  # an untimed path plays at 0.5 mm/s x speed
                t = min(float(self.gui.time.value) + dt_s * speed, float(self.gui.time.max))
                if t >= self.gui.time.max:
                    self.playing = None
                set_value(self.gui.time, t)  # drives show_time (final text and plots too)
            elif self.playing == "fixator":
                rate = float(self.gui.speed.value) * 0.2  # moves per second
                x = min(float(self.gui.move.value) + dt_s * rate, float(self.gui.move.max))
                if x >= self.gui.move.max:
                    self.playing = None
                set_value(self.gui.move, x)

    def remove(self) -> None:
        """Remove this session's scene nodes and GUI (the tab stays connected)."""
        with self.lock:
            self.playing = None
            self._clear_views()
            for c in reversed(self.gui.containers):
                c.remove()
            self.gui.containers.clear()
            self.content = None


def summary_markdown(c: PlanContent) -> str:
    """The plan's verdict and figures, for the GUI."""
    p = c.plan
    lines = [f"**{c.case.name}**"]
    verdict = p.get("verdict") or p.get("status")
    lines.append(f"status `{p.get('status')}` · verdict `{verdict}`")
    if p.get("path_length_mm") is not None:
        lines.append(
            f"path {p['path_length_mm']:.2f} mm · {p.get('path_nodes')} / {p.get('total_nodes')}"
            f" nodes"
        )
    cert = p.get("certificate")
    if cert:
        if cert.get("passed"):
            lines.append("certificate **passed**")
        else:
            lines.append(
                f"**NOT CERTIFIED**: {', '.join(cert.get('failed') or [])} "
                f"{cert.get('reason') or p.get('verdict_reason') or ''}".strip()
            )
        if cert.get("fk_max_deviation_mm") is not None:
            lines.append(f"FK deviation {cert['fk_max_deviation_mm']:.2g} mm")
    if c.motion.unit == "s":
        lines.append(f"duration {c.motion.end:.1f} s")
    else:
        lines.append("no timed trajectory: played along the path (untimed)")
    if c.fixator is not None:
        sched = p.get("schedule") or {}
        lines.append(
            f"fixator: {sched.get('total_days')} days, {len(c.fixator.steps) - 1} strut moves"
        )
    return "  \n".join(lines)


def readout_markdown(x: float, unit: str, state: RobotState) -> str:
    rods = " ".join(f"{v:.1f}" for v in state.rod_lengths_mm)
    p = state.position_mm
    return (
        f"{'t' if unit == 's' else 's'} = {x:.2f} {unit} · p = ({p[0]:.2f}, {p[1]:.2f}, "
        f"{p[2]:.2f}) mm  \nrods [mm]: {rods}  \nmax hinge {float(np.max(state.hinge_deg)):.1f}°"
    )


def strut_markdown(fx: FixatorMotion, k: int, f: float) -> str:
    """``Day d, session s: order 3-**6**-5-4-2-1 · strut 6 -> 647.5 mm``."""
    step = fx.steps[k]
    if step.strut is None:
        return "Day 0: struts as mounted  \n" + " ".join(f"{v:.1f}" for v in step.lengths_after_mm)
    parts = step.order.split("-") if step.order else []
    if step.index_in_session < len(parts):
        parts[step.index_in_session] = f"**{parts[step.index_in_session]}**"
    verb = "turning" if f < 1.0 - 1e-9 else "turned"
    reading = step.lengths_after_mm[step.strut - 1]
    return (
        f"Day {step.day}, session {step.session}: order {'-'.join(parts)}  \n"
        f"{verb} strut **{step.strut}** to {reading:.1f} mm (move {k} of {len(fx.steps) - 1})"
    )
