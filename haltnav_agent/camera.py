"""The level pinhole camera every renderer, local policy, scorer and image editor assumes.

Square pixels with ``f = (W / 2) / tan(HFOV / 2)`` and the principal point at the image centre
in pixel-centre coordinates (``cx = (W - 1) / 2``, ``cy = (H - 1) / 2``). Row 0 is the top of
the image and column 0 its left; a ray's slopes are ``right / forward`` per column and
``down / forward`` per row.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import numpy.typing as npt

__all__ = ["Pinhole", "focal_px", "principal_point", "ray_slopes"]


def focal_px(width: int, hfov_deg: float) -> float:
    """Focal length in pixels (horizontal and vertical) of an image ``width`` pixels wide."""
    return (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)


def principal_point(width: int, height: int) -> tuple[float, float]:
    """``(cx, cy)``: the image centre, in pixel-centre coordinates."""
    return ((width - 1) / 2.0, (height - 1) / 2.0)


@lru_cache(maxsize=32)
def ray_slopes(
    width: int, height: int, hfov_deg: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """``(right / forward per column, down / forward per row)``, read-only, shapes (W,), (H,)."""
    # Cached per image geometry: renderers and scorers ask for them every frame.
    f = focal_px(width, hfov_deg)
    cx, cy = principal_point(width, height)
    cols = np.asarray((np.arange(width) - cx) / f, np.float64)
    rows = np.asarray((np.arange(height) - cy) / f, np.float64)
    for a in (cols, rows):
        a.setflags(write=False)
    return cols, rows


class Pinhole:
    """The intrinsics of a camera with ``width``, ``height`` and ``hfov_deg`` (a mixin)."""

    width: int
    height: int
    hfov_deg: float

    @property
    def focal(self) -> float:
        """Focal length in pixels (horizontal and vertical: square pixels)."""
        return focal_px(self.width, self.hfov_deg)

    @property
    def cx(self) -> float:
        """Principal point column (image centre, in pixel-centre coordinates)."""
        return principal_point(self.width, self.height)[0]

    @property
    def cy(self) -> float:
        """Principal point row."""
        return principal_point(self.width, self.height)[1]
