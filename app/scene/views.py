"""View classes: each owns its viser scene nodes, with update, visibility and ``remove()``.

After viser's URDF helper (``viser.extras.ViserUrdf``): a view is built on a
``SceneApi`` (``server.scene`` for every tab, ``client.scene`` for one), under a
root name of its own, and never touches nodes it did not create. Coordinates are
converted to the viewer's metres by :mod:`app.scene.adapters`; labels say mm.

- :class:`HexapodView`: base ring, moving ring, twelve joints, six rods
  (cylinders between their joints, coloured by the margin to their length limits,
  see :func:`rod_colour`), per-rod labels (length, both hinge angles) on demand.
- :class:`SolidView`: a cylinder or a trimesh (bone, fragment), optionally with a
  translucent safety shell, optionally moving with the platform.
- :class:`SpheresView`: keep-out spheres, the safety margin as a translucent shell.
- :class:`LinesView`: polylines and segment sets (paths, planner tree), workspace box.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import trimesh
import viser

from app.scene.adapters import FloatArray, m_from_mm, wxyz_from_matrix, wxyz_z_to
from app.scene.content import RobotState
from planning.robot import HexapodGeometry

RGB = tuple[int, int, int]
NDArrayInt = Any

ROD_OK: RGB = (70, 130, 180)
"""Rod colour with a comfortable margin to both length limits (steel blue)."""
ROD_WARN: RGB = (255, 140, 0)
"""Rod colour within the warning margin of a length limit (orange)."""
ROD_LIMIT: RGB = (220, 20, 60)
"""Rod colour at or past a length limit (crimson)."""
ROD_HIGHLIGHT: RGB = (50, 205, 50)
"""The strut being turned in a fixator playback (green), unless at a limit."""
RING_COLOUR: RGB = (150, 150, 160)
PLATFORM_COLOUR: RGB = (110, 110, 200)
BONE_COLOUR: RGB = (235, 225, 200)
FRAGMENT_COLOUR: RGB = (225, 200, 160)
SPHERE_COLOUR: RGB = (200, 40, 40)
SHELL_COLOUR: RGB = (255, 120, 120)
SHELL_OPACITY = 0.25

LABEL_AT = 0.3
"""Where along a rod (from its base joint) its label sits: the rods cross higher up."""
WARN_FRACTION = 0.05
"""Warning margin as a fraction of the rod's length range (5 %, 11.6 mm by default)."""
WARN_MIN_MM = 5.0


def warning_margin_mm(geometry: HexapodGeometry) -> float:
    """Margin to a rod length limit under which a rod is drawn in the warning colour."""
    span = geometry.rod_length_max_mm - geometry.rod_length_min_mm
    return max(WARN_MIN_MM, WARN_FRACTION * span)


def rod_margins_mm(geometry: HexapodGeometry, lengths_mm: Any) -> FloatArray:
    """``(6,)`` signed margin of each rod to its nearer length limit (negative = past it)."""
    x = np.asarray(lengths_mm, dtype=float)
    return np.minimum(x - geometry.rod_length_min_mm, geometry.rod_length_max_mm - x)


def rod_colour(margin_mm: float, warn_mm: float) -> RGB:
    """:data:`ROD_OK`, :data:`ROD_WARN` (``0 < margin < warn_mm``) or :data:`ROD_LIMIT`."""
    if margin_mm <= 0.0:
        return ROD_LIMIT
    if margin_mm < warn_mm:
        return ROD_WARN
    return ROD_OK


def torus_mesh(
    major_mm: float, minor_mm: float, n_major: int = 64, n_minor: int = 10
) -> tuple[FloatArray, NDArrayInt]:
    """Vertices ``(n_major * n_minor, 3)`` (mm) and faces of a torus around z in z = 0."""
    u = np.linspace(0.0, 2 * np.pi, n_major, endpoint=False)
    v = np.linspace(0.0, 2 * np.pi, n_minor, endpoint=False)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    r = major_mm + minor_mm * np.cos(vv)
    verts = np.stack([r * np.cos(uu), r * np.sin(uu), minor_mm * np.sin(vv)], axis=-1)
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    a = i * n_minor + j
    b = ((i + 1) % n_major) * n_minor + j
    c = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
    d = i * n_minor + (j + 1) % n_minor
    faces = np.concatenate([np.stack([a, b, c], -1), np.stack([a, c, d], -1)]).reshape(-1, 3)
    return verts.reshape(-1, 3), faces.astype(np.int32)


class NodeGroup:
    """Scene nodes owned together: shown or hidden together, removed together."""

    def __init__(self, scene: viser.SceneApi, root: str) -> None:
        self.scene = scene
        self.root = root.rstrip("/")
        self.handles: list[viser.SceneNodeHandle] = []
        self._visible = True
        self.frame = self._own(scene.add_frame(self.root, show_axes=False))

    def _own(self, handle: Any) -> Any:
        self.handles.append(handle)
        return handle

    @property
    def names(self) -> list[str]:
        """Scene-tree names of the nodes this group created."""
        return [h.name for h in self.handles]

    @property
    def visible(self) -> bool:
        return self._visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self._visible = bool(value)
        self.frame.visible = self._visible  # the children follow their parent frame

    def remove(self) -> None:
        """Remove every node of the group (children before parents)."""
        for h in reversed(self.handles):
            h.remove()
        self.handles.clear()


class HexapodView(NodeGroup):
    """The 6-UPU robot: rings, joints and rods, updated to a :class:`RobotState`.

    Nodes (under ``root``): ``base_ring``, ``base_joint_i``, ``platform`` (a frame at
    the platform pose) with ``platform/ring`` and ``platform/joint_i``, ``rod_i``
    (cylinders, height = rod length) and ``rod_i_label``.
    """

    def __init__(self, scene: viser.SceneApi, root: str, geometry: HexapodGeometry) -> None:
        super().__init__(scene, root)
        self.geometry = geometry
        self.warn_mm = warning_margin_mm(geometry)
        g = geometry
        tube_mm = g.ring_tube_radius_mm if g.rings_modelled else 8.0
        base_r = g.base_ring_radius_mm or float(np.mean(np.linalg.norm(g.base_joints_mm, axis=1)))
        plat_r = g.platform_ring_radius_mm or float(
            np.mean(np.linalg.norm(g.platform_joints_mm, axis=1))
        )
        v, f = torus_mesh(base_r, tube_mm)
        self._own(
            scene.add_mesh_simple(f"{self.root}/base_ring", m_from_mm(v), f, color=RING_COLOUR)
        )
        joint_r = float(m_from_mm(max(g.rod_diameter_mm, 10.0) * 0.75))
        for i, b in enumerate(g.base_joints_mm):
            self._own(
                scene.add_icosphere(
                    f"{self.root}/base_joint_{i + 1}",
                    radius=joint_r,
                    color=RING_COLOUR,
                    position=tuple(m_from_mm(b)),
                )
            )
        self.platform = self._own(scene.add_frame(f"{self.root}/platform", show_axes=False))
        v, f = torus_mesh(plat_r, tube_mm)
        self._own(
            scene.add_mesh_simple(
                f"{self.root}/platform/ring", m_from_mm(v), f, color=PLATFORM_COLOUR
            )
        )
        for i, p in enumerate(g.platform_joints_mm):
            self._own(
                scene.add_icosphere(
                    f"{self.root}/platform/joint_{i + 1}",
                    radius=joint_r,
                    color=PLATFORM_COLOUR,
                    position=tuple(m_from_mm(p)),
                )
            )
        rod_r = float(m_from_mm(max(g.rod_diameter_mm, 4.0) / 2.0))
        self.rods = [
            self._own(
                scene.add_cylinder(
                    f"{self.root}/rod_{i + 1}", radius=rod_r, height=0.5, color=ROD_OK
                )
            )
            for i in range(6)
        ]
        self.labels = [
            self._own(
                scene.add_label(
                    f"{self.root}/rod_{i + 1}_label", text=f"rod {i + 1}", visible=False
                )
            )
            for i in range(6)
        ]
        self.colours: list[RGB] = [ROD_OK] * 6
        self._labels_visible = False
        self.state: RobotState | None = None
        self.highlight: int | None = None

    @property
    def labels_visible(self) -> bool:
        return self._labels_visible

    @labels_visible.setter
    def labels_visible(self, value: bool) -> None:
        self._labels_visible = bool(value)
        for label in self.labels:
            label.visible = self._labels_visible
        if self._labels_visible and self.state is not None:
            self._update_labels(self.state)

    def rod_colours(self, lengths_mm: Any, highlight: int | None = None) -> list[RGB]:
        """Colour of each rod at these lengths; ``highlight`` (1-6) marks a turned strut."""
        margins = rod_margins_mm(self.geometry, lengths_mm)
        out = [rod_colour(float(m), self.warn_mm) for m in margins]
        if highlight is not None and out[highlight - 1] == ROD_OK:
            out[highlight - 1] = ROD_HIGHLIGHT
        return out

    def update(self, state: RobotState, highlight: int | None = None) -> None:
        """Move the platform and the rods to ``state`` (call inside ``atomic()``)."""
        self.state, self.highlight = state, highlight
        self.platform.position = tuple(m_from_mm(state.position_mm))
        self.platform.wxyz = tuple(wxyz_from_matrix(state.rotation))
        top = state.position_mm[None, :] + self.geometry.platform_joints_mm @ state.rotation.T
        bottom = self.geometry.base_joints_mm
        colours = self.rod_colours(state.rod_lengths_mm, highlight)
        for i, rod in enumerate(self.rods):
            d = top[i] - bottom[i]
            rod.position = tuple(m_from_mm((top[i] + bottom[i]) / 2.0))
            rod.wxyz = tuple(wxyz_z_to(d))
            rod.height = float(m_from_mm(np.linalg.norm(d)))
            if colours[i] != self.colours[i]:
                rod.color = colours[i]
        self.colours = colours
        if self._labels_visible:
            self._update_labels(state)

    def label_texts(self, state: RobotState) -> list[str]:
        """``i: L mm · base hinge°/platform hinge°`` for each rod."""
        return [
            f"{i + 1}: {state.rod_lengths_mm[i]:.1f} mm · {state.hinge_deg[i]:.1f}°"
            f"/{state.hinge_deg[6 + i]:.1f}°"
            for i in range(6)
        ]

    def _update_labels(self, state: RobotState) -> None:
        top = state.position_mm[None, :] + self.geometry.platform_joints_mm @ state.rotation.T
        mid = self.geometry.base_joints_mm + LABEL_AT * (top - self.geometry.base_joints_mm)
        for label, text, p in zip(self.labels, self.label_texts(state), mid, strict=True):
            label.text = text
            label.position = tuple(m_from_mm(p))


class SolidView(NodeGroup):
    """A cylinder along local z, or a trimesh, with an optional translucent shell.

    ``mesh`` (mm, in the frame of the solid) replaces the cylinder when given, so an
    uploaded STL is drawn by passing the trimesh. The view's root frame carries the
    pose: :meth:`update` moves it (a fragment rides on the platform).
    """

    def __init__(
        self,
        scene: viser.SceneApi,
        root: str,
        *,
        radius_mm: float,
        z_min_mm: float,
        z_max_mm: float,
        center_xy_mm: Sequence[float] = (0.0, 0.0),
        shell_mm: float = 0.0,
        color: RGB = BONE_COLOUR,
        mesh: trimesh.Trimesh | None = None,
    ) -> None:
        super().__init__(scene, root)
        cx, cy = float(center_xy_mm[0]), float(center_xy_mm[1])
        zc, h = (z_min_mm + z_max_mm) / 2.0, z_max_mm - z_min_mm
        if mesh is not None:
            self.body = self._own(
                scene.add_mesh_simple(
                    f"{self.root}/body",
                    m_from_mm(np.asarray(mesh.vertices, dtype=float)),
                    np.asarray(mesh.faces, dtype=np.int32),
                    color=color,
                )
            )
        else:
            self.body = self._own(
                scene.add_cylinder(
                    f"{self.root}/body",
                    radius=float(m_from_mm(radius_mm)),
                    height=float(m_from_mm(h)),
                    color=color,
                    position=tuple(m_from_mm([cx, cy, zc])),
                )
            )
        self.shell = None
        if shell_mm > 0.0:  # the uniform offset, drawn as the cylinder grown by it
            self.shell = self._own(
                scene.add_cylinder(
                    f"{self.root}/shell",
                    radius=float(m_from_mm(radius_mm + shell_mm)),
                    height=float(m_from_mm(h + 2 * shell_mm)),
                    color=SHELL_COLOUR,
                    opacity=SHELL_OPACITY,
                    position=tuple(m_from_mm([cx, cy, zc])),
                    cast_shadow=False,
                )
            )

    def update(self, position_mm: Any, rotation: Any) -> None:
        self.frame.position = tuple(m_from_mm(position_mm))
        self.frame.wxyz = tuple(wxyz_from_matrix(rotation))


class SpheresView(NodeGroup):
    """Keep-out spheres (solid, true radius) and their safety shells (translucent)."""

    def __init__(
        self,
        scene: viser.SceneApi,
        root: str,
        centers_mm: Any,
        radii_mm: Any,
        margins_mm: Any,
    ) -> None:
        super().__init__(scene, root)
        self.shells: list[Any] = []
        for i, (c, r, m) in enumerate(
            zip(np.asarray(centers_mm, float), radii_mm, margins_mm, strict=True)
        ):
            self._own(
                scene.add_icosphere(
                    f"{self.root}/sphere_{i + 1}",
                    radius=float(m_from_mm(r)),
                    color=SPHERE_COLOUR,
                    position=tuple(m_from_mm(c)),
                )
            )
            if m > 0:
                self.shells.append(
                    self._own(
                        scene.add_icosphere(
                            f"{self.root}/shell_{i + 1}",
                            radius=float(m_from_mm(r + m)),
                            color=SHELL_COLOUR,
                            opacity=SHELL_OPACITY,
                            position=tuple(m_from_mm(c)),
                            cast_shadow=False,
                        )
                    )
                )

    @property
    def shells_visible(self) -> bool:
        return all(s.visible for s in self.shells)

    @shells_visible.setter
    def shells_visible(self, value: bool) -> None:
        for s in self.shells:
            s.visible = bool(value)


class LinesView(NodeGroup):
    """Line segments ``(E, 2, 3)`` mm (a tree, a box's edges) or a polyline ``(N, 3)`` mm."""

    def __init__(
        self,
        scene: viser.SceneApi,
        root: str,
        points_mm: Any,
        color: RGB,
        *,
        thickness_px: float = 2.0,
    ) -> None:
        super().__init__(scene, root)
        pts = np.asarray(points_mm, dtype=float)
        segments = pts if pts.ndim == 3 else np.stack([pts[:-1], pts[1:]], axis=1)
        self.n_segments = len(segments)
        if self.n_segments:
            self.lines = self._own(
                scene.add_line_segments(
                    f"{self.root}/lines",
                    m_from_mm(segments),
                    color,
                    thickness=thickness_px,
                    thickness_units="screen",
                )
            )


def box_edges_mm(low_mm: Any, high_mm: Any) -> FloatArray:
    """``(12, 2, 3)`` edges of an axis-aligned box."""
    lo, hi = np.asarray(low_mm, float), np.asarray(high_mm, float)
    corners = np.array([[hi[k] if (i >> k) & 1 else lo[k] for k in range(3)] for i in range(8)])
    edges = [(i, i | (1 << k)) for i in range(8) for k in range(3) if not (i >> k) & 1]
    return np.stack([corners[[a, b]] for a, b in edges])
