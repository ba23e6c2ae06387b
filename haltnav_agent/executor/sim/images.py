"""Writing rendered frames to PNG: RGB, colour-mapped depth, and 16-bit millimetre depth."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import UserError
from haltnav_agent.outputs import write_image

__all__ = ["depth_colour", "depth_mm16", "write_png"]


def depth_colour(depth: npt.NDArray[np.float32], max_depth: float) -> npt.NDArray[np.uint8]:
    """Depth as a TURBO colour image (near blue, far red); pixels without depth are black."""
    scaled = (np.clip(depth / max_depth, 0.0, 1.0) * 255.0).astype(np.uint8)
    bgr = cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)
    bgr[depth <= 0.0] = 0
    return np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), np.uint8)


def depth_mm16(depth: npt.NDArray[np.float32]) -> npt.NDArray[np.uint16]:
    """Depth in whole millimetres as ``uint16`` (0 = no reading; capped at 65.535 m)."""
    mm = np.rint(np.nan_to_num(depth, nan=0.0, posinf=0.0) * 1000.0)
    return np.clip(mm, 0, 65535).astype(np.uint16)


def write_png(path: str | Path, image: npt.NDArray[np.uint8] | npt.NDArray[np.uint16]) -> Path:
    """Write an RGB ``(H, W, 3)`` or single-channel ``(H, W)`` image; returns the path.

    Raises:
        UserError: The name does not end in ``.png``.
        OutputError: The file cannot be written (missing folders are made).
    """
    out = Path(path)
    if out.suffix.lower() != ".png":
        raise UserError(f"{out}: image files are written as PNG; use a .png name")
    data = cv2.cvtColor(image, cv2.COLOR_RGB2BGR) if image.ndim == 3 else image
    return write_image(out, data)
