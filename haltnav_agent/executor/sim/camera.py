"""The simulated camera, the rendered frame, and the renderer interface.

Conventions shared by every renderer: the level pinhole camera of :mod:`haltnav_agent.camera`
at ``height_m`` above the floor, looking along the robot's heading. Depth is the z-buffer
distance along the optical axis (not the ray length), float32 metres; where nothing is within
``max_depth`` it is 0 (``beyond="zero"``, the :class:`~haltnav_agent.types.Observation`
convention) or ``max_depth`` (``beyond="clip"``, habitat's clipping).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from haltnav_agent.camera import Pinhole, ray_slopes
from haltnav_agent.errors import UserError
from haltnav_agent.types import Pose

__all__ = ["Camera", "Frame", "Renderer"]


@dataclass(frozen=True)
class Camera(Pinhole):
    """Camera intrinsics and depth range.

    Attributes:
        width: Image width in pixels.
        height: Image height in pixels.
        hfov_deg: Horizontal field of view in degrees.
        height_m: Height of the optical centre above the floor.
        max_depth: Farthest depth reported, metres.
        beyond: What depth pixels farther than ``max_depth`` hold: ``zero`` or ``clip``.
    """

    width: int = 320
    height: int = 240
    hfov_deg: float = 79.0
    height_m: float = 0.88
    max_depth: float = 10.0
    beyond: Literal["zero", "clip"] = "zero"

    def __post_init__(self) -> None:
        if self.width < 2 or self.height < 2:
            raise UserError(f"image size must be at least 2x2, got {self.width}x{self.height}")
        if not 1.0 <= self.hfov_deg <= 170.0:
            raise UserError(f"hfov_deg must be in [1, 170], got {self.hfov_deg}")
        if self.height_m <= 0.0:
            raise UserError(f"camera height must be positive, got {self.height_m}")
        if self.max_depth <= 0.0:
            raise UserError(f"max_depth must be positive, got {self.max_depth}")
        if self.beyond not in ("zero", "clip"):
            raise UserError(f"beyond must be 'zero' or 'clip', got {self.beyond!r}")

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view in degrees."""
        return math.degrees(2.0 * math.atan((self.height / 2.0) / self.focal))

    @property
    def col_slope(self) -> npt.NDArray[np.float64]:
        """``right / forward`` of each column's ray, shape ``(W,)``, read-only."""
        return ray_slopes(self.width, self.height, self.hfov_deg)[0]

    @property
    def row_slope(self) -> npt.NDArray[np.float64]:
        """``down / forward`` of each row's ray, shape ``(H,)``, read-only."""
        return ray_slopes(self.width, self.height, self.hfov_deg)[1]

    def finish_depth(self, depth: npt.NDArray[np.float32]) -> None:
        """Apply the ``max_depth``/``beyond`` convention in place."""
        far = depth > self.max_depth
        depth[far] = 0.0 if self.beyond == "zero" else self.max_depth


@dataclass(frozen=True, eq=False)
class Frame:
    """One rendered view.

    Attributes:
        rgb: ``uint8 (H, W, 3)``.
        depth: ``float32 (H, W)`` metres (see the module docstring for the convention).
        pose: Where the camera's robot stood.
        renderer: The renderer's name.
    """

    rgb: npt.NDArray[np.uint8]
    depth: npt.NDArray[np.float32]
    pose: Pose
    renderer: str


@runtime_checkable
class Renderer(Protocol):
    """Renders the simulated world from a pose."""

    name: str

    def render(self, pose: Pose) -> Frame:
        """The RGB-D view from ``pose`` (its level resolved)."""
        ...

    def close(self) -> None:
        """Release what the renderer holds (a physics server); idempotent."""
        ...
