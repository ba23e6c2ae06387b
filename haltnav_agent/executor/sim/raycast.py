"""Pure-numpy egocentric RGB-D renderer for the 2.5-D world.

:func:`~haltnav_agent.executor.sim.columns.column_layers` finds what each image column sees (the
nearest wall, and every lower thing in front of it); this module paints those layers far to near
over a floor and ceiling computed from per-row distances, with stripes, seams, height bands and
fog from the materials. The floor is tiled and coloured by the area kind under each pixel.

Work per frame is proportional to (columns x primitives in range); the level's arrays are
cached until the obstacles change, and image buffers are reused (the returned frame is a copy).
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.executor.sim.camera import Camera, Frame
from haltnav_agent.executor.sim.columns import Layers, LevelArrays, column_layers, level_arrays
from haltnav_agent.executor.sim.palette import (
    CEILING_RGB,
    FLOOR_RGB,
    FOG_RGB,
    SURFACE_KINDS,
    VOID_FLOOR_RGB,
)
from haltnav_agent.executor.sim.raster import GridSpec
from haltnav_agent.executor.sim.world import World
from haltnav_agent.types import Pose

__all__ = ["Raycaster"]

Level = str | None
F32 = np.float32
_N_BUCKETS = 16
_TILE_CELLS = 5


def _pack(rgb: npt.NDArray[np.floating]) -> npt.NDArray[np.uint32]:
    """``(..., 3)`` floats in 0..255 to little-endian RGBA words (alpha 255)."""
    c = np.clip(rgb, 0.0, 255.0).astype(np.uint32)
    return np.asarray(c[..., 0] | (c[..., 1] << 8) | (c[..., 2] << 16) | np.uint32(0xFF000000))


class Raycaster:
    """Renders a :class:`World` with numpy only.

    Args:
        world: The world to render.
        camera: Intrinsics and depth range.
        render_range: Nothing farther is drawn (it fades into fog towards this distance).
        floor_texture: Tile the floor and colour it by area kind (costs about a fifth of the
            frame time); off gives a plain shaded floor.
    """

    name = "numpy"

    def __init__(
        self,
        world: World,
        camera: Camera | None = None,
        *,
        render_range: float = 30.0,
        floor_texture: bool = True,
    ) -> None:
        self.world = world
        self.camera = camera or Camera()
        self.render_range = float(max(render_range, self.camera.max_depth))
        self.floor_texture = floor_texture
        h, w = self.camera.height, self.camera.width
        self._rows = np.arange(h, dtype=np.int32)[:, None]
        self._tmp = np.empty((h, w), np.int32)
        self._mask = np.empty((h, w), bool)
        self._img = np.empty((h, w), np.uint32)
        self._dep = np.empty((h, w), F32)
        self._slope = self.camera.col_slope
        self._levels: dict[Level, tuple[int, LevelArrays]] = {}
        self._bg: dict[float, tuple[npt.NDArray[np.uint32], npt.NDArray[np.float32]]] = {}
        self._floors: dict[Level, tuple[GridSpec, npt.NDArray[np.int32]]] = {}
        self._floor_rows = self._floor_geometry()
        self._floor_table = self._floor_palette()

    def close(self) -> None:
        """Nothing to release."""

    # ---- cached per level and per camera -----------------------------------------------------

    def _arrays(self, level: Level) -> LevelArrays:
        hit = self._levels.get(level)
        if hit is not None and hit[0] == self.world.version:
            return hit[1]
        arr = level_arrays(self.world.prims(level))
        self._levels[level] = (self.world.version, arr)
        return arr

    def _fog(self, dist: npt.NDArray[np.floating]) -> npt.NDArray[np.float32]:
        start = min(8.0, 0.5 * self.render_range)
        return np.asarray(
            np.clip((dist - start) / (self.render_range - start), 0.0, 1.0) ** 1.5, F32
        )

    def _floor_geometry(self) -> tuple[int, npt.NDArray[np.float32], npt.NDArray[np.intp]]:
        cam = self.camera
        v = cam.row_slope
        rows = np.nonzero(v > 0)[0]
        dist = cam.height_m / v[rows]
        keep = dist <= self.render_range
        rows, dist = rows[keep], dist[keep]
        bucket = np.minimum((dist / self.render_range * _N_BUCKETS).astype(np.intp), _N_BUCKETS - 1)
        first = int(rows[0]) if len(rows) else cam.height
        return first, dist.astype(F32), bucket

    def _floor_palette(self) -> npt.NDArray[np.uint32]:
        kinds = [VOID_FLOOR_RGB, *(FLOOR_RGB[k][0] for k in SURFACE_KINDS)]
        kinds_b = [VOID_FLOOR_RGB, *(FLOOR_RGB[k][1] for k in SURFACE_KINDS)]
        mids = (np.arange(_N_BUCKETS) + 0.5) / _N_BUCKETS * self.render_range
        fog = self._fog(mids)[:, None]
        table = np.zeros((len(kinds), 2, _N_BUCKETS), np.uint32)
        for i, (a, b) in enumerate(zip(kinds, kinds_b, strict=True)):
            for j, rgb in enumerate((a, b)):
                shade = (0.92 - 0.3 * mids / self.render_range)[:, None]
                col = np.array(rgb, F32)[None, :] * shade * (1 - fog) + np.array(FOG_RGB) * fog
                table[i, j] = _pack(col)
        return table.reshape(-1)

    def _background(self, ceiling: float) -> tuple[npt.NDArray[np.uint32], npt.NDArray[np.float32]]:
        hit = self._bg.get(ceiling)
        if hit is not None:
            return hit
        cam = self.camera
        v = cam.row_slope.astype(np.float64)
        with np.errstate(divide="ignore"):
            dist = np.where(
                v > 0, cam.height_m / v, np.where(v < 0, (ceiling - cam.height_m) / -v, np.inf)
            )
        fog = self._fog(np.minimum(dist, self.render_range))[:, None]
        floor_rgb = np.array(FLOOR_RGB["corridor"][0], F32)
        ceil_rgb = np.array(CEILING_RGB, F32)
        base = np.where(
            (v > 0)[:, None],
            floor_rgb * 0.8,
            ceil_rgb * (0.8 + 0.2 * np.abs(v) / max(np.abs(v).max(), 1e-9))[:, None],
        )
        col = base * (1 - fog) + np.array(FOG_RGB, F32) * fog
        col = np.where((dist > self.render_range)[:, None], np.array(FOG_RGB, F32), col)
        img = np.repeat(_pack(col)[:, None], cam.width, axis=1)
        dep = np.repeat(dist.astype(F32)[:, None], cam.width, axis=1)
        self._bg[ceiling] = (img, dep)
        return img, dep

    def _floor_raster(self, level: Level) -> tuple[GridSpec, npt.NDArray[np.int32]]:
        """Per 10 cm cell: the first index into the floor palette (kind, tile parity)."""
        hit = self._floors.get(level)
        if hit is None:
            geo = self.world.levels[level]
            grid = GridSpec.covering(geo.bounds, 0.1)
            img = np.zeros(grid.shape, np.uint8)
            for fl in geo.floors:
                grid.fill_polygons(img, [fl.polygon], fl.kind_index + 1)
            iy = (np.arange(grid.ny, dtype=np.int32) // _TILE_CELLS)[:, None]
            ix = (np.arange(grid.nx, dtype=np.int32) // _TILE_CELLS)[None, :]
            checker = (iy + ix) & 1
            base = (img.astype(np.int32) * 2 + checker) * _N_BUCKETS
            hit = (grid, base.reshape(-1).astype(np.int32))
            self._floors[level] = hit
        return hit

    # ---- per frame ---------------------------------------------------------------------------

    def _paint_floor(
        self,
        ox: float,
        oy: float,
        dx: npt.NDArray[np.float32],
        dy: npt.NDArray[np.float32],
        level: Level,
        from_row: int,
    ) -> None:
        first, dist, bucket = self._floor_rows
        skip = max(from_row - first, 0)
        if skip >= len(dist):
            return
        first, dist, bucket = first + skip, dist[skip:], bucket[skip:]
        grid, raster = self._floor_raster(level)
        inv = 1.0 / grid.res
        d = dist[:, None]
        ix = ((ox - grid.x0) * inv + d * (dx[None, :] * inv)).astype(np.int32)
        iy = ((oy - grid.y0) * inv + d * (dy[None, :] * inv)).astype(np.int32)
        np.clip(ix, 0, grid.nx - 1, out=ix)
        np.clip(iy, 0, grid.ny - 1, out=iy)
        iy *= grid.nx
        iy += ix
        idx = np.take(raster, iy)
        idx += bucket[:, None]
        np.take(self._floor_table, idx, out=self._img[first : first + len(dist)])

    def _paint(
        self,
        top: npt.NDArray[np.int32],
        bot: npt.NDArray[np.int32],
        colour: npt.NDArray[np.uint32],
        depth: npt.NDArray[np.float32] | None,
        cap_z: npt.NDArray[np.float32] | None = None,
    ) -> None:
        span = np.maximum(bot - top, 0).astype(np.uint32)
        np.subtract(self._rows, top[None, :], out=self._tmp)
        np.less(self._tmp.view(np.uint32), span[None, :], out=self._mask)
        np.copyto(self._img, colour[None, :], where=self._mask)
        if depth is None:
            return
        if cap_z is None:
            np.copyto(self._dep, depth[None, :], where=self._mask)
            return
        # A closed footprint's inner face stands for its top: the depth of the plane z = top.
        cam = self.camera
        with np.errstate(divide="ignore", invalid="ignore"):
            plane = (cam.height_m - cap_z[None, :]) * (cam.focal / (self._rows - cam.cy))
        per_pixel = np.where(np.isnan(cap_z)[None, :], depth[None, :], plane).astype(F32)
        np.copyto(self._dep, per_pixel, where=self._mask)

    def _rows_of(
        self,
        z_lo: npt.NDArray[np.float32],
        z_hi: npt.NDArray[np.float32],
        t: npt.NDArray[np.float32],
    ) -> tuple[npt.NDArray[np.int32], npt.NDArray[np.int32]]:
        cam = self.camera
        h = cam.height
        k = cam.focal / t
        r_top = cam.cy + (cam.height_m - z_hi) * k
        r_bot = cam.cy + (cam.height_m - z_lo) * k
        top = np.ceil(np.clip(r_top, 0, h)).astype(np.int32)
        bot = (np.floor(np.clip(r_bot, -1, h - 1)) + 1).astype(np.int32)
        bad = ~np.isfinite(t) | (z_hi <= z_lo)
        top[bad] = 0
        bot[bad] = 0
        return top, bot

    def render(self, pose: Pose) -> Frame:
        """Render the view from ``pose`` (on ``pose.level``)."""
        cam = self.camera
        la = self._arrays(pose.level)
        ox, oy = float(pose.x), float(pose.y)
        c, s = float(np.cos(pose.yaw)), float(np.sin(pose.yaw))
        dx = (c + self._slope * s).astype(F32)
        dy = (s - self._slope * c).astype(F32)
        bg_img, bg_dep = self._background(la.ceiling)
        np.copyto(self._img, bg_img)
        np.copyto(self._dep, bg_dep)
        layers = column_layers(la, ox, oy, c, s, cam, self.render_range)
        if self.floor_texture:
            # Only rows below the highest wall foot show floor anywhere.
            t_wall = layers.t[0]
            with np.errstate(divide="ignore"):
                foot = cam.cy + cam.focal * cam.height_m / t_wall
            self._paint_floor(ox, oy, dx, dy, pose.level, int(np.floor(foot.min())))
        self._draw(layers)
        cam.finish_depth(self._dep)
        rgba = self._img.view(np.uint8).reshape(cam.height, cam.width, 4)
        rgb = np.asarray(cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB), np.uint8)
        return Frame(rgb=rgb, depth=self._dep.copy(), pose=pose, renderer=self.name)

    def _draw(self, lay: Layers) -> None:
        arr = self.world.materials.arrays()
        t = np.asarray(lay.t, F32)
        mat = np.asarray(lay.mat, np.intp)
        u = np.asarray(lay.u, F32)
        fac = np.asarray(lay.shade, F32).copy()
        period = arr["period"][mat]
        has = period > 0
        phase = u / np.where(has, period, 1.0)
        whole = np.floor(phase)
        fac *= np.where(has, 1.0 - arr["contrast"][mat] * (whole % 2), 1.0)
        fac *= np.where(has & ((phase - whole) * period < arr["seam"][mat]), 0.62, 1.0)
        edge = arr["edge"][mat]
        fac *= np.where((u < edge) | (u > np.asarray(lay.length, F32) - edge), 0.6, 1.0)
        fog = self._fog(np.where(np.isfinite(t), t, self.render_range))[..., None]
        fog_rgb = np.array(FOG_RGB, F32)
        base = _pack(arr["rgb"][mat] * fac[..., None] * (1 - fog) + fog_rgb * fog)
        band_rgb = arr["band_rgb"][mat] * fac[..., None, None]
        bands = _pack(band_rgb * (1 - fog[..., None]) + fog_rgb * fog[..., None])
        z0 = np.asarray(lay.z0, F32)
        z1 = np.asarray(lay.z1, F32)
        n_bands = arr["n_bands"][mat]
        caps = np.asarray(lay.cap, bool)
        # The wall first, then lower things from the farthest to the nearest.
        for k in [0, *range(t.shape[0] - 1, 0, -1)]:
            top, bot = self._rows_of(z0[k], z1[k], t[k])
            cap_z = np.where(caps[k], z1[k], np.nan).astype(F32) if caps[k].any() else None
            self._paint(top, bot, base[k], t[k], cap_z)
            for b in range(int(n_bands[k].max()) if n_bands.size else 0):
                lo = np.maximum(z0[k], arr["band_lo"][mat[k], b])
                hi = np.minimum(z1[k], arr["band_hi"][mat[k], b])
                bt, bb = self._rows_of(lo, hi, t[k])
                self._paint(bt, bb, bands[k, :, b], None)
