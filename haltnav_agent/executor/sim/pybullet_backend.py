"""An optional renderer that draws the same world with a real engine: pybullet's TinyRenderer.

Install with ``pip install 'haltnav-agent[pybullet]'``. It runs headless (``p.DIRECT`` +
``ER_TINY_RENDERER``, no GL). Each level becomes static meshes (both faces of every wall, one
mesh per material; the floor per area kind; a ceiling), stacked ``level_spacing`` metres apart so
one scene holds every floor; obstacles are separate bodies, added and removed as the world's
obstacles change. Depth is linearised from the z-buffer, so it follows the same conventions as
the numpy renderer (perpendicular metres, 0 beyond ``max_depth``). Motion and collisions stay in
:class:`~haltnav_agent.executor.sim.world.World`; this class only draws.
"""

from __future__ import annotations

import contextlib
import math
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import DependencyMissing
from haltnav_agent.executor.sim.camera import Camera, Frame
from haltnav_agent.executor.sim.obstacles import ObstacleShape
from haltnav_agent.executor.sim.palette import CEILING_RGB, FLOOR_RGB
from haltnav_agent.executor.sim.world import World
from haltnav_agent.types import Pose

__all__ = ["PybulletRenderer"]

Level = str | None
_FACE_OFFSET = 0.01
_MAX_QUADS = 4000


def _pybullet() -> ModuleType:
    try:
        import pybullet
    except ImportError as exc:
        raise DependencyMissing("pybullet", "pybullet", "The pybullet renderer") from exc
    return pybullet


def _rgba(rgb: tuple[int, int, int] | npt.NDArray[np.floating]) -> list[float]:
    return [float(rgb[0]) / 255.0, float(rgb[1]) / 255.0, float(rgb[2]) / 255.0, 1.0]


class PybulletRenderer:
    """Renders a :class:`World` with pybullet (headless TinyRenderer).

    Args:
        world: The world.
        camera: Intrinsics and depth range (the same as the numpy renderer's).
        render_range: The far clipping plane.
        level_spacing: Vertical distance between the stacked levels.
    """

    name = "pybullet"

    def __init__(
        self,
        world: World,
        camera: Camera | None = None,
        *,
        render_range: float = 30.0,
        level_spacing: float = 100.0,
    ) -> None:
        self._p = _pybullet()
        self.world = world
        self.camera = camera or Camera()
        self.render_range = float(max(render_range, self.camera.max_depth))
        self._spacing = level_spacing
        self._cid: int | None = self._p.connect(self._p.DIRECT)
        self._levels = {lvl: i for i, lvl in enumerate(world.levels)}
        self._bodies: dict[str, list[int]] = {}
        self._synced = -1
        for lvl in world.levels:
            self._build_level(lvl)

    def close(self) -> None:
        """Disconnect from the physics server (idempotent)."""
        if self._cid is not None:
            self._p.disconnect(physicsClientId=self._cid)
            self._cid = None

    def __del__(self) -> None:
        # Interpreter shutdown may already have torn pybullet down.
        with contextlib.suppress(Exception):
            self.close()

    # ---- scene -------------------------------------------------------------------------------

    def _mesh(self, verts: list[list[float]], idx: list[int], rgba: list[float]) -> None:
        p = self._p
        vs = p.createVisualShape(
            p.GEOM_MESH, vertices=verts, indices=idx, rgbaColor=rgba, physicsClientId=self._cid
        )
        p.createMultiBody(
            baseVisualShapeIndex=vs, basePosition=[0, 0, 0], physicsClientId=self._cid
        )

    def _build_level(self, level: Level) -> None:
        geo = self.world.levels[level]
        z_off = self._levels[level] * self._spacing
        mats = self.world.materials.materials
        quads: dict[int, list[tuple[float, ...]]] = {}
        for (ax, ay, bx, by), (z0, z1), ml, mr in zip(
            geo.segs, geo.seg_z, geo.mat_left, geo.mat_right, strict=True
        ):
            length = math.hypot(bx - ax, by - ay)
            if length < 1e-6:
                continue
            nx, ny = -(by - ay) / length, (bx - ax) / length
            for side, mat in ((1.0, int(ml)), (-1.0, int(mr))):
                ox, oy = side * _FACE_OFFSET * nx, side * _FACE_OFFSET * ny
                quads.setdefault(mat, []).append(
                    (ax + ox, ay + oy, bx + ox, by + oy, z0 + z_off, z1 + z_off)
                )
        for mat, qs in quads.items():
            for start in range(0, len(qs), _MAX_QUADS):
                verts: list[list[float]] = []
                idx: list[int] = []
                for ax, ay, bx, by, z0, z1 in qs[start : start + _MAX_QUADS]:
                    k = len(verts)
                    verts += [[ax, ay, z0], [bx, by, z0], [bx, by, z1], [ax, ay, z1]]
                    idx += [k, k + 1, k + 2, k, k + 2, k + 3, k, k + 2, k + 1, k, k + 3, k + 2]
                self._mesh(verts, idx, _rgba(mats[mat].rgb))
        self._build_floor(level, z_off)
        min_x, min_y, max_x, max_y = geo.bounds
        zc = z_off + geo.ceiling
        verts = [[min_x, min_y, zc], [max_x, min_y, zc], [max_x, max_y, zc], [min_x, max_y, zc]]
        self._mesh(verts, [0, 1, 2, 0, 2, 3, 0, 2, 1, 0, 3, 2], _rgba(CEILING_RGB))

    def _build_floor(self, level: Level, z_off: float) -> None:
        import shapely

        by_kind: dict[str, tuple[list[list[float]], list[int]]] = {}
        for fl in self.world.levels[level].floors:
            poly = shapely.make_valid(shapely.Polygon(fl.polygon))
            tris = shapely.constrained_delaunay_triangles(poly)
            verts, idx = by_kind.setdefault(fl.kind, ([], []))
            for tri in shapely.get_parts(tris):
                if tri.is_empty:
                    continue
                k = len(verts)
                for x, y in list(tri.exterior.coords)[:3]:
                    verts.append([x, y, z_off])
                idx += [k, k + 1, k + 2, k, k + 2, k + 1]
        for kind, (verts, idx) in by_kind.items():
            if verts:
                self._mesh(verts, idx, _rgba(FLOOR_RGB[kind][0]))  # type: ignore[index]

    def _sync(self) -> None:
        if self._synced == self.world.version:
            return
        p = self._p
        shapes = {**self.world.object_shapes(), **self.world.obstacle_shapes()}
        for oid in [o for o in self._bodies if o not in shapes]:
            for b in self._bodies.pop(oid):
                p.removeBody(b, physicsClientId=self._cid)
        for oid, shape in shapes.items():
            if oid not in self._bodies:
                self._bodies[oid] = self._obstacle_bodies(shape)
        self._synced = self.world.version

    def _body(
        self, shape_type: int, pos: list[float], yaw: float, rgba: list[float], **kw: Any
    ) -> int:
        p = self._p
        vs = p.createVisualShape(shape_type, rgbaColor=rgba, physicsClientId=self._cid, **kw)
        orn = p.getQuaternionFromEuler([0.0, 0.0, yaw])
        body: int = p.createMultiBody(
            baseVisualShapeIndex=vs,
            basePosition=pos,
            baseOrientation=orn,
            physicsClientId=self._cid,
        )
        return body

    def _obstacle_bodies(self, shape: ObstacleShape) -> list[int]:
        mats = self.world.materials.materials
        out: list[int] = []
        for level in shape.levels:
            if level not in self._levels:
                continue
            z_off = self._levels[level] * self._spacing
            if shape.footprints:
                # Boxes and signs: one solid cuboid per footprint rectangle.
                for poly, mat, (z0, z1) in zip(
                    shape.footprints, shape.seg_mat[::4], shape.seg_z[::4], strict=False
                ):
                    c = poly.mean(axis=0)
                    length = float(np.hypot(*(poly[1] - poly[0])))
                    width = float(np.hypot(*(poly[2] - poly[1])))
                    yaw = math.atan2(poly[0][1] - poly[1][1], poly[0][0] - poly[1][0])
                    half = [length / 2.0, width / 2.0, (z1 - z0) / 2.0]
                    pos = [float(c[0]), float(c[1]), z_off + (z0 + z1) / 2.0]
                    out.append(
                        self._body(
                            self._p.GEOM_BOX, pos, yaw, _rgba(mats[int(mat)].rgb), halfExtents=half
                        )
                    )
            else:
                for (ax, ay, bx, by), (z0, z1), mat in zip(
                    shape.segs, shape.seg_z, shape.seg_mat, strict=True
                ):
                    length = math.hypot(bx - ax, by - ay)
                    yaw = math.atan2(by - ay, bx - ax)
                    half = [length / 2.0, 0.025, (z1 - z0) / 2.0]
                    pos = [(ax + bx) / 2.0, (ay + by) / 2.0, z_off + (z0 + z1) / 2.0]
                    out.append(
                        self._body(
                            self._p.GEOM_BOX, pos, yaw, _rgba(mats[int(mat)].rgb), halfExtents=half
                        )
                    )
            for (cx, cy, r), (z0, z1), mat in zip(
                shape.circles, shape.circ_z, shape.circ_mat, strict=True
            ):
                m = mats[int(mat)]
                cuts = [z0, *(b.z_lo for b in m.bands), z1]
                colours = [m.rgb, *(b.rgb for b in m.bands)]
                for lo, hi, rgb in zip(cuts, cuts[1:], colours, strict=False):
                    hi = min(hi, z1)
                    if hi - lo < 1e-3:
                        continue
                    pos = [float(cx), float(cy), z_off + (lo + hi) / 2.0]
                    out.append(
                        self._body(
                            self._p.GEOM_CYLINDER,
                            pos,
                            0.0,
                            _rgba(rgb),
                            radius=float(r),
                            length=float(hi - lo),
                        )
                    )
        return out

    # ---- rendering ---------------------------------------------------------------------------

    def render(self, pose: Pose) -> Frame:
        """Render the view from ``pose`` (on ``pose.level``)."""
        if self._cid is None:
            raise RuntimeError("the pybullet renderer is closed")
        self._sync()
        p, cam = self._p, self.camera
        z = self._levels[pose.level] * self._spacing + cam.height_m
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        view = p.computeViewMatrix([pose.x, pose.y, z], [pose.x + c, pose.y + s, z], [0, 0, 1])
        near, far = 0.05, self.render_range
        proj = p.computeProjectionMatrixFOV(cam.vfov_deg, cam.width / cam.height, near, far)
        _, _, rgba, zbuf, _ = p.getCameraImage(
            cam.width,
            cam.height,
            view,
            proj,
            renderer=p.ER_TINY_RENDERER,
            shadow=0,
            lightDirection=[0.4, 0.7, 1.0],
            physicsClientId=self._cid,
        )
        rgb = np.asarray(rgba, np.uint8).reshape(cam.height, cam.width, 4)[..., :3].copy()
        zb = np.asarray(zbuf, np.float64).reshape(cam.height, cam.width)
        depth = (far * near / (far - (far - near) * zb)).astype(np.float32)
        depth[zb >= 1.0 - 1e-7] = np.inf
        cam.finish_depth(depth)
        return Frame(rgb=rgb, depth=depth, pose=pose, renderer=self.name)
