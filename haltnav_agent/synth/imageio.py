"""Reading and writing RGB(-D) frames: PNG/JPG colour, 16-bit PNG depth in mm, .npy depth."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.outputs import write_image

__all__ = ["DEPTH_PNG_SCALE", "read_depth", "read_rgb", "write_depth_png", "write_rgb"]

# 16-bit depth PNGs store millimetres (the convention of RealSense, Azure Kinect, TUM and
# ScanNet recordings), so 65.535 m is the farthest value and 1 mm the resolution.
DEPTH_PNG_SCALE = 0.001


def read_rgb(path: str | Path) -> npt.NDArray[np.uint8]:
    """Read a colour image (PNG, JPG, anything OpenCV decodes) as ``uint8`` RGB ``(H, W, 3)``.

    Grey images are repeated into three channels; 16-bit colour is scaled down; alpha dropped.

    Raises:
        UserError: The file is missing or not a readable image.
    """
    p = Path(path)
    if not p.is_file():
        raise UserError(f"image {str(p)!r} does not exist")
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise UserError(f"image {str(p)!r} is not an image OpenCV can read")
    if img.dtype == np.uint16:
        img = (img // 257).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise UserError(f"image {str(p)!r} has unsupported pixel type {img.dtype}")
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    elif img.shape[2] == 4:
        img = img[:, :, :3]
    rgb = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return np.ascontiguousarray(rgb, dtype=np.uint8)


def read_depth(path: str | Path, *, png_scale: float = DEPTH_PNG_SCALE) -> npt.NDArray[np.float32]:
    """Read a depth map as ``float32`` metres (0 = no return).

    Accepts a 16-bit PNG (values times ``png_scale`` = metres; millimetres by default) or a
    ``.npy`` array (floats are metres, integers millimetres).

    Raises:
        UserError: The file is missing, unreadable, or not a single-channel depth map.
    """
    p = Path(path)
    if not p.is_file():
        raise UserError(f"depth file {str(p)!r} does not exist")
    if p.suffix.lower() == ".npy":
        try:
            arr = np.load(p, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise UserError(f"depth file {str(p)!r} is not a readable .npy array: {exc}") from None
        if np.issubdtype(arr.dtype, np.integer):
            depth = arr.astype(np.float32) * np.float32(DEPTH_PNG_SCALE)
        elif np.issubdtype(arr.dtype, np.floating):
            depth = arr.astype(np.float32)
        else:
            raise UserError(f"depth file {str(p)!r} has unsupported dtype {arr.dtype}")
    else:
        raw = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise UserError(f"depth file {str(p)!r} is not an image OpenCV can read")
        if raw.dtype != np.uint16:
            raise UserError(
                f"depth file {str(p)!r} is {raw.dtype}, not a 16-bit PNG; save depth in "
                "millimetres as uint16 PNG or as a .npy array"
            )
        depth = raw.astype(np.float32) * np.float32(png_scale)
    if depth.ndim == 3 and depth.shape[2] == 1:
        depth = depth[:, :, 0]
    if depth.ndim != 2:
        raise UserError(f"depth file {str(p)!r} has shape {depth.shape}; expected (H, W)")
    depth = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float32)
    return depth


def write_rgb(path: str | Path, rgb: npt.NDArray[np.uint8]) -> None:
    """Write an RGB ``uint8`` image; the suffix picks the format (``.png`` or ``.jpg``)."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise UserError(f"cannot write {str(path)!r}: expected uint8 (H, W, 3), got {rgb.shape}")
    write_image(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def write_depth_png(
    path: str | Path, depth: npt.NDArray[np.floating], *, png_scale: float = DEPTH_PNG_SCALE
) -> None:
    """Write metres as a 16-bit PNG of ``depth / png_scale`` (millimetres by default)."""
    units = np.nan_to_num(np.asarray(depth, dtype=np.float64) / png_scale, nan=0.0, posinf=0.0)
    raw = np.clip(np.rint(units), 0, 65535).astype(np.uint16)
    write_image(path, raw)
