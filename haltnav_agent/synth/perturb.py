"""The OpenCV compositor: edits a traversable image into an obstructed one.

A procedurally drawn obstacle (:mod:`haltnav_agent.synth.sprites`) is placed on the floor ahead
of the robot, scaled by the distance of its floor contact point (from the depth map where there
is one, else from a pinhole-and-horizon estimate), brightened or darkened towards its
surroundings, given a contact shadow and blended in with Poisson cloning
(``cv2.seamlessClone``). The depth map, where present, gets the obstacle's distance written in.
It works on any RGB(-D) image, simulator frames and real robot recordings alike.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.camera import focal_px, principal_point
from haltnav_agent.errors import UserError
from haltnav_agent.synth.sprites import SPRITE_KINDS, SPRITE_SIZE_M, draw_sprite
from haltnav_agent.types import DepthImage, PerturbResult, RGBImage

__all__ = [
    "DEFAULT_CAMERA",
    "CameraModel",
    "CvCompositor",
    "Placement",
    "check_rgbd",
    "plan_placement",
]

# Background pixels kept around a sprite for Poisson blending, and the margin that keeps the
# padded patch inside the image (seamlessClone rejects patches that touch the border).
_PAD = 7
_MARGIN = _PAD + 1
# Spots drawn before giving up on finding floor (the last one is used regardless).
_TRIES = 12


@dataclass(frozen=True)
class CameraModel:
    """The pinhole camera used where the image has no depth.

    Attributes:
        hfov_deg: Horizontal field of view.
        height_m: Camera height above the floor.
        pitch_down_deg: Downward tilt of the optical axis (0 = level, horizon mid-image).
    """

    hfov_deg: float = 79.0
    height_m: float = 0.88
    pitch_down_deg: float = 0.0

    def focal_px(self, width: int) -> float:
        """Focal length in pixels for an image ``width`` pixels wide."""
        return focal_px(width, self.hfov_deg)

    def floor_distance(self, row: float, height: int, width: int) -> float | None:
        """Distance along the floor to the point seen at ``row``; None at or above the horizon."""
        f = self.focal_px(width)
        cy = principal_point(width, height)[1]
        angle = math.atan2(row - cy, f) + math.radians(self.pitch_down_deg)
        if angle <= 1e-3:
            return None
        return self.height_m / math.tan(angle)


DEFAULT_CAMERA = CameraModel()


@dataclass(frozen=True)
class Placement:
    """Where an obstacle goes in the image.

    Attributes:
        u: Column of the floor contact point (bottom centre of the obstacle).
        v: Row of the floor contact point.
        distance_m: Camera distance of the contact point.
        width_px: Obstacle width in pixels at that distance.
        height_px: Obstacle height in pixels.
        depth_source: ``depth`` (read from the depth map) or ``horizon`` (pinhole estimate).
    """

    u: int
    v: int
    distance_m: float
    width_px: int
    height_px: int
    depth_source: str


def check_rgbd(
    rgb: npt.NDArray[np.uint8],
    depth: npt.NDArray[np.float32] | None,
    mask: npt.NDArray[np.bool_] | None,
) -> None:
    """Raise :class:`UserError` unless ``rgb`` is ``(H, W, 3)`` uint8 and the others match it."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise UserError(f"rgb must be uint8 of shape (H, W, 3), got {rgb.dtype} {rgb.shape}")
    if depth is not None and depth.shape != rgb.shape[:2]:
        raise UserError(f"depth shape {depth.shape} does not match the image {rgb.shape[:2]}")
    if mask is not None and mask.shape != rgb.shape[:2]:
        raise UserError(f"mask shape {mask.shape} does not match the image {rgb.shape[:2]}")
    if mask is not None and not np.any(mask):
        raise UserError("mask is empty: mark the floor region where the obstacle may go")


def _depth_at(depth: npt.NDArray[np.float32], u: int, v: int) -> float | None:
    h, w = depth.shape
    win = depth[max(0, v - 2) : min(h, v + 3), max(0, u - 2) : min(w, u + 3)]
    good = win[np.isfinite(win) & (win > 0)]
    return float(np.median(good)) if good.size else None


def plan_placement(
    shape: tuple[int, ...],
    depth: npt.NDArray[np.float32] | None,
    mask: npt.NDArray[np.bool_] | None,
    kind: str,
    rng: np.random.Generator,
    *,
    camera: CameraModel = DEFAULT_CAMERA,
    floor_rows: tuple[float, float] = (0.66, 0.9),
    floor_cols: tuple[float, float] = (0.38, 0.62),
    distance_range: tuple[float, float] = (0.6, 6.0),
) -> Placement:
    """Choose the floor contact point of an obstacle and its size in pixels.

    With a ``mask`` the contact point is the bottom of the mask around its median column (the
    user said where the floor ahead is); without one it is drawn from the lower middle of the
    image, where the floor in front of a forward-looking robot camera is (rows 0.66-0.9 of
    the height: about 1.7 to 4 m ahead of a level camera 0.88 m up with a 79 degree HFOV).
    """
    h, w = int(shape[0]), int(shape[1])
    if mask is not None:
        rows, cols = np.nonzero(mask)
        u = int(np.median(cols))
        near = np.abs(cols - u) <= max(2, w // 40)
        v = int(np.percentile(rows[near] if np.any(near) else rows, 90))
        dist = None if depth is None else _depth_at(depth, u, v)
    else:
        # With depth, a spot is floor when its depth is near what the level camera predicts
        # there; a much nearer reading is a wall or furniture, so try another spot.
        for _ in range(_TRIES):
            v = int(rng.uniform(*floor_rows) * h)
            u = int(rng.uniform(*floor_cols) * w)
            dist = None if depth is None else _depth_at(depth, u, v)
            expect = camera.floor_distance(v, h, w)
            if dist is None or expect is None or dist >= 0.7 * expect:
                break
    source = "depth" if dist is not None else "horizon"
    if dist is None:
        dist = camera.floor_distance(v, h, w) or distance_range[1]
    dist = float(np.clip(dist, *distance_range))
    f = camera.focal_px(w)
    wm, hm = SPRITE_SIZE_M[kind]
    scale = float(rng.uniform(0.9, 1.1))
    return Placement(
        u=u,
        v=v,
        distance_m=dist,
        width_px=max(4, round(f * wm * scale / dist)),
        height_px=max(4, round(f * hm * scale / dist)),
        depth_source=source,
    )


def _luma(img: npt.NDArray[np.uint8]) -> npt.NDArray[np.float32]:
    return (0.299 * img[..., 0] + 0.587 * img[..., 1] + 0.114 * img[..., 2]).astype(np.float32)


def _unchanged(rgb: RGBImage, depth: DepthImage | None, kind: str, message: str) -> PerturbResult:
    """The input again (copies, no mask): the obstacle could not be drawn, for ``message``."""
    return PerturbResult(
        rgb.copy(),
        None if depth is None else depth.copy(),
        np.zeros(rgb.shape[:2], bool),
        kind,
        status="unchanged",
        message=message,
    )


class CvCompositor:
    """Procedural obstacle sprites cloned onto the floor ahead (the built-in ``Inpainter``).

    Args:
        kinds: Sprite kinds to draw from (``box``, ``cleaning_cart``, ``wet_floor_sign``,
            ``people``); a call draws one at random unless ``kind`` is given.
        seed: Seed of the generator behind kind, placement, size and colour choices.
        camera: The camera model for images without depth.
        light_strength: Exponent in [0, 1] of the brightness match: 0 keeps the sprite's own
            brightness, 1 makes its mean equal the surroundings' mean.
    """

    name = "opencv"

    def __init__(
        self,
        *,
        kinds: Sequence[str] = SPRITE_KINDS,
        seed: int = 0,
        camera: CameraModel = DEFAULT_CAMERA,
        light_strength: float = 0.5,
    ) -> None:
        unknown = [k for k in kinds if k not in SPRITE_SIZE_M]
        if unknown or not kinds:
            raise UserError(
                f"unknown obstacle kinds {unknown or '(none given)'}; "
                f"choose from {', '.join(SPRITE_KINDS)}"
            )
        self.kinds = tuple(kinds)
        self.camera = camera
        self.light_strength = float(light_strength)
        self._rng = np.random.default_rng(seed)

    def inpaint(
        self,
        rgb: npt.NDArray[np.uint8],
        depth: npt.NDArray[np.float32] | None = None,
        mask: npt.NDArray[np.bool_] | None = None,
        *,
        kind: str | None = None,
    ) -> PerturbResult:
        """Draw one obstacle into the floor region ahead (or into ``mask``).

        Args:
            rgb: The traversable image, ``uint8`` ``(H, W, 3)``.
            depth: Its depth in metres (0 = no return), or None.
            mask: Optional ``bool`` ``(H, W)`` floor region the obstacle must stand in.
            kind: Force a sprite kind instead of drawing one.

        Raises:
            UserError: Shapes or types do not fit, or ``kind`` is unknown.
        """
        check_rgbd(rgb, depth, mask)
        kind = kind or str(self._rng.choice(self.kinds))
        if kind not in SPRITE_SIZE_M:
            raise UserError(
                f"unknown obstacle kind {kind!r}; choose from {', '.join(SPRITE_KINDS)}"
            )
        h, w = rgb.shape[:2]
        pl = plan_placement(rgb.shape, depth, mask, kind, self._rng, camera=self.camera)
        sprite = draw_sprite(kind, pl.width_px, pl.height_px, self._rng)
        # Image rectangle of the sprite, clipped so the cloned patch keeps off the border.
        x0, y0 = pl.u - pl.width_px // 2, pl.v - pl.height_px + 1
        cx0, cy0 = max(x0, _MARGIN), max(y0, _MARGIN)
        cx1, cy1 = min(x0 + pl.width_px, w - _MARGIN), min(y0 + pl.height_px, h - _MARGIN)
        if cx1 - cx0 < 2 or cy1 - cy0 < 2:
            return _unchanged(rgb, depth, kind, "obstacle falls outside the image")
        s_rgb = sprite.rgb[cy0 - y0 : cy1 - y0, cx0 - x0 : cx1 - x0]
        s_alpha = sprite.alpha[cy0 - y0 : cy1 - y0, cx0 - x0 : cx1 - x0]
        if int(np.count_nonzero(s_alpha > 127)) < 8:
            return _unchanged(rgb, depth, kind, "too little of the obstacle is visible")
        out = self._shadow(rgb, pl, (cx0, cx1))
        s_rgb = self._light(out, s_rgb, s_alpha, (cx0, cy0, cx1, cy1))
        out = self._clone(out, s_rgb, s_alpha, (cx0, cy0))
        cover = np.zeros((h, w), bool)
        cover[cy0:cy1, cx0:cx1] = s_alpha > 127
        new_depth = None
        if depth is not None:
            new_depth = depth.copy()
            z = np.float32(pl.distance_m)
            region = new_depth[cover]
            new_depth[cover] = np.where((region <= 0) | (region > z), z, region)
        return PerturbResult(
            rgb=out,
            depth=new_depth,
            mask=cover,
            kind=kind,
            status="edited",
            distance_m=pl.distance_m,
            depth_source="depth" if pl.depth_source == "depth" else "horizon",
            message=f"{kind} placed {pl.distance_m:.2f} m ahead at column {pl.u}",
        )

    def _shadow(
        self, rgb: npt.NDArray[np.uint8], pl: Placement, cols: tuple[int, int]
    ) -> npt.NDArray[np.uint8]:
        """Darken a soft ellipse where the obstacle meets the floor."""
        h, w = rgb.shape[:2]
        shade = np.zeros((h, w), np.float32)
        axes = (max(2, (cols[1] - cols[0]) // 2 + 2), max(1, pl.height_px // 14))
        cv2.ellipse(shade, (pl.u, min(pl.v, h - 1)), axes, 0, 0, 360, 1.0, -1)
        k = 2 * max(1, axes[1]) + 1
        shade = np.asarray(cv2.GaussianBlur(shade, (k, k), 0), dtype=np.float32)
        out = rgb.astype(np.float32) * (1.0 - 0.35 * shade[..., None])
        return np.clip(out, 0, 255).astype(np.uint8)

    def _light(
        self,
        dst: npt.NDArray[np.uint8],
        s_rgb: npt.NDArray[np.uint8],
        s_alpha: npt.NDArray[np.uint8],
        box: tuple[int, int, int, int],
    ) -> npt.NDArray[np.uint8]:
        """Scale the sprite towards the mean brightness of the region around it."""
        x0, y0, x1, y1 = box
        h, w = dst.shape[:2]
        pad_x, pad_y = max(4, (x1 - x0) // 3), max(4, (y1 - y0) // 3)
        ring = dst[max(0, y0 - pad_y) : min(h, y1 + pad_y), max(0, x0 - pad_x) : min(w, x1 + pad_x)]
        bg = float(_luma(ring).mean())
        on = s_alpha > 127
        fg = float(_luma(s_rgb)[on].mean()) if np.any(on) else bg
        # A partial match keeps the obstacle's own contrast (a yellow sign stays brighter than
        # a grey floor) while following the scene's exposure.
        gain = float(np.clip((max(bg, 1.0) / max(fg, 1.0)) ** self.light_strength, 0.4, 1.8))
        return np.clip(s_rgb.astype(np.float32) * gain, 0, 255).astype(np.uint8)

    def _clone(
        self,
        dst: npt.NDArray[np.uint8],
        s_rgb: npt.NDArray[np.uint8],
        s_alpha: npt.NDArray[np.uint8],
        origin: tuple[int, int],
    ) -> npt.NDArray[np.uint8]:
        """Poisson-blend the sprite into ``dst`` with its top-left corner at ``origin``."""
        x0, y0 = origin
        ph, pw = s_alpha.shape
        p = _PAD
        under = dst[y0 - p : y0 + ph + p, x0 - p : x0 + pw + p].astype(np.float32)
        alpha = np.zeros(under.shape[:2], np.float32)
        alpha[p : p + ph, p : p + pw] = s_alpha.astype(np.float32) / 255.0
        fg = np.zeros_like(under)
        fg[p : p + ph, p : p + pw] = s_rgb
        a = alpha[..., None]
        # The source is the sprite pasted over the real background and the clone mask is the
        # alpha grown by more than the 3-pixel erosion seamlessClone applies inside: the
        # patch boundary then matches the destination, the obstacle keeps its edges, and the
        # Poisson solve only evens out light at the seam. (A tight mask washes it out.)
        src = np.clip(a * fg + (1.0 - a) * under, 0, 255).astype(np.uint8)
        clone_mask = cv2.dilate((alpha > 0).astype(np.uint8) * 255, np.ones((11, 11), np.uint8))
        clone_mask[0, :] = clone_mask[-1, :] = 0
        clone_mask[:, 0] = clone_mask[:, -1] = 0
        bx, by, bw, bh = cv2.boundingRect(clone_mask)
        center = (x0 - p + bx + bw // 2, y0 - p + by + bh // 2)
        try:
            blended = cv2.seamlessClone(src, dst, clone_mask, center, cv2.NORMAL_CLONE)
            return np.asarray(blended, dtype=np.uint8)
        except cv2.error:
            # Border-hugging patches can trip OpenCV's ROI checks; a plain alpha paste is the
            # honest fallback for them.
            out = dst.copy()
            out[y0 - p : y0 + ph + p, x0 - p : x0 + pw + p] = src
            return out
