"""The JSON wire format of ``POST /eval_vln``, shared by the HTTP policy client and server.

It follows StreamVLN's real-world server (image + instruction + reset flag in, an action list
out) with a JSON body instead of multipart or pickle. Request fields:

- ``reset`` (bool): start a new snippet; the server forgets its state.
- ``instruction`` (str): the snippet's instruction.
- ``image`` (str): base64 PNG, RGB, ``uint8`` ``H x W x 3``.
- ``depth`` (str, optional): base64 16-bit greyscale PNG of **millimetres** (metres x
  :data:`DEPTH_SCALE` = 1000, rounded, clipped to 65535 = 65.5 m); 0 means no return. InternVLA-N1's
  server uses 1/10000 m instead: ``depth_scale`` (units per metre) says which, default 1000.
- ``pose`` (``[x, y, yaw]``, optional): the robot's odometry pose, metres and radians.
- ``level`` (str or null, optional): the floor the robot is on.
- ``target`` (``[forward, left]``, optional): where the snippet ends, in the **robot frame**
  (x forward, y left, metres), so that map-aware servers need no map.
- ``passage_segment`` (``[[f, l], [f, l]]``, optional): the target passage's ends, robot frame.
- ``arrive_radius`` (float, optional), ``camera`` (``{"hfov_deg", "height_m"}``, optional),
  ``step`` (int, optional).

Images may be PNG or JPEG (depth PNG only). Their size is read from the file header before
anything is decoded, so a small file that claims a huge image is refused without decoding it.

Reply: ``{"action": [int, ...]}`` (plus an optional ``"reason"`` string) with the codes 0 STOP,
1 FORWARD, 2 TURN_LEFT, 3 TURN_RIGHT (4 LOOK_UP, 5 LOOK_DOWN); errors come back as
``{"error": "...", "field": "..."}`` with a 4xx/5xx status.
"""

from __future__ import annotations

import base64
import binascii
import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from haltnav_agent.errors import BackendError, BadRequest, UserError
from haltnav_agent.types import Observation, Pose, Snippet

__all__ = [
    "DEPTH_SCALE",
    "MAX_ACTION",
    "MAX_IMAGE_PIXELS",
    "ImageHeader",
    "decode_depth",
    "decode_rgb",
    "encode_depth",
    "encode_rgb",
    "image_header",
    "parse_actions",
    "request_body",
    "to_robot",
    "to_world",
]

DEPTH_SCALE = 1000.0
"""Depth PNG units per metre: millimetres."""

MAX_ACTION = 5
"""The highest action code of the shared VLN action space (LOOK_DOWN)."""

MAX_IMAGE_PIXELS = 2048 * 2048
"""Default cap on a decoded image (a 640x480 VLN frame is 0.3 Mpx, 1080p is 2.1 Mpx)."""

_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# JPEG start-of-frame markers (those that carry the image size): C0-CF except DHT, JPG, DAC.
_JPEG_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def encode_rgb(rgb: npt.NDArray[np.uint8]) -> str:
    """Base64 PNG of an RGB image."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise UserError(f"rgb must be uint8 HxWx3, got {rgb.dtype} {rgb.shape}")
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise UserError("could not encode the RGB image as PNG")
    return base64.b64encode(buf.tobytes()).decode("ascii")


def encode_depth(depth: npt.NDArray[np.floating], scale: float = DEPTH_SCALE) -> str:
    """Base64 16-bit PNG of a metric depth image (``scale`` units per metre)."""
    if depth.ndim != 2:
        raise UserError(f"depth must be HxW, got shape {depth.shape}")
    d = np.nan_to_num(np.asarray(depth, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    units = np.clip(np.rint(d * scale), 0, 65535).astype(np.uint16)
    ok, buf = cv2.imencode(".png", units)
    if not ok:
        raise UserError("could not encode the depth image as PNG")
    return base64.b64encode(buf.tobytes()).decode("ascii")


@dataclass(frozen=True)
class ImageHeader:
    """What an image file's header says, read without decoding it.

    Attributes:
        format: ``"png"`` or ``"jpeg"``.
        width: Pixels per row.
        height: Rows.
        bit_depth: Bits per sample (PNG; 8 for JPEG).
        grey: True for single-channel images (PNG colour type 0, one-component JPEG).
    """

    format: str
    width: int
    height: int
    bit_depth: int
    grey: bool


def image_header(raw: bytes, field: str = "image") -> ImageHeader:
    """The size and kind of a PNG or JPEG file from its header alone.

    Raises:
        BadRequest: ``raw`` is neither a PNG nor a JPEG with a readable size (naming ``field``).
    """
    if raw.startswith(_PNG_MAGIC):
        if len(raw) < 33 or raw[12:16] != b"IHDR":
            raise BadRequest(f"'{field}' is a truncated PNG (no IHDR header)", field=field)
        width, height = struct.unpack(">II", raw[16:24])
        return _checked(ImageHeader("png", width, height, raw[24], raw[25] == 0), field)
    if raw.startswith(b"\xff\xd8"):
        i = 2
        while i + 4 <= len(raw):
            if raw[i] != 0xFF:
                break
            marker = raw[i + 1]
            if marker == 0xFF:  # fill byte
                i += 1
                continue
            if marker == 0x01 or 0xD0 <= marker <= 0xD7:  # markers without a length
                i += 2
                continue
            (length,) = struct.unpack(">H", raw[i + 2 : i + 4])
            if marker in _JPEG_SOF and i + 10 <= len(raw):
                height, width = struct.unpack(">HH", raw[i + 5 : i + 9])
                return _checked(ImageHeader("jpeg", width, height, 8, raw[i + 9] == 1), field)
            if marker == 0xDA or length < 2:  # scan data before any frame header
                break
            i += 2 + length
        raise BadRequest(f"'{field}' is a JPEG without a readable frame header", field=field)
    if not raw:
        raise BadRequest(f"'{field}' is empty", field=field)
    raise BadRequest(f"'{field}' is not a PNG or JPEG image", field=field)


def _checked(h: ImageHeader, field: str) -> ImageHeader:
    if h.width < 1 or h.height < 1:
        raise BadRequest(f"'{field}' is {h.width}x{h.height} pixels: empty", field=field)
    return h


def _image(field: str, text: Any, max_pixels: int) -> tuple[ImageHeader, npt.NDArray[Any]]:
    if not isinstance(text, str):
        raise BadRequest(f"'{field}' must be a base64 PNG string", field=field)
    try:
        raw = base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError):
        raise BadRequest(f"'{field}' is not valid base64", field=field) from None
    head = image_header(raw, field)
    if head.width * head.height > max_pixels:
        raise BadRequest(
            f"'{field}' is {head.width}x{head.height} = {head.width * head.height} pixels, "
            f"over the limit of {max_pixels}",
            field=field,
            status=413,
        )
    try:
        img = cv2.imdecode(np.frombuffer(raw, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error:
        img = None
    if img is None or img.shape[:2] != (head.height, head.width):
        raise BadRequest(f"'{field}' is a damaged {head.format.upper()} file", field=field)
    return head, img


def decode_rgb(text: Any, max_pixels: int = MAX_IMAGE_PIXELS) -> npt.NDArray[np.uint8]:
    """An RGB ``uint8`` image from :func:`encode_rgb`'s text (grey images are expanded).

    Raises:
        BadRequest: Not a base64 PNG/JPEG, not 8-bit, or over ``max_pixels`` (status 413).
    """
    _, img = _image("image", text, max_pixels)
    if img.dtype != np.uint8:
        raise BadRequest("'image' must be an 8-bit PNG", field="image")
    if img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)
    elif img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2RGB)
    else:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return np.ascontiguousarray(img, dtype=np.uint8)


def decode_depth(
    text: Any, scale: float = DEPTH_SCALE, max_pixels: int = MAX_IMAGE_PIXELS
) -> npt.NDArray[np.float32]:
    """Metric ``float32`` depth from :func:`encode_depth`'s text.

    Raises:
        BadRequest: Not a base64 16-bit grey PNG, or over ``max_pixels`` (status 413).
    """
    head, img = _image("depth", text, max_pixels)
    if head.format != "png" or img.ndim != 2 or img.dtype != np.uint16:
        raise BadRequest("'depth' must be a single-channel 16-bit PNG", field="depth")
    return (img.astype(np.float32) / np.float32(scale)).astype(np.float32)


def to_robot(pose: Pose, x: float, y: float) -> tuple[float, float]:
    """A map point in the robot frame ``(forward, left)``."""
    dx, dy = x - pose.x, y - pose.y
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return (c * dx + s * dy, -s * dx + c * dy)


def to_world(pose: Pose, forward: float, left: float) -> tuple[float, float]:
    """A robot-frame point ``(forward, left)`` on the map."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return (pose.x + c * forward - s * left, pose.y + s * forward + c * left)


def request_body(
    observation: Observation,
    snippet: Snippet,
    *,
    reset: bool,
    instruction: str,
    send_pose: bool = True,
    send_target: bool = True,
) -> dict[str, Any]:
    """The JSON object for one ``POST /eval_vln``."""
    pose = observation.pose
    body: dict[str, Any] = {
        "reset": reset,
        "instruction": instruction,
        "image": encode_rgb(observation.rgb),
        "depth": encode_depth(observation.depth),
        "depth_scale": DEPTH_SCALE,
        "step": observation.step,
        "camera": {"hfov_deg": observation.hfov_deg},
    }
    if "camera_height_m" in observation.info:
        body["camera"]["height_m"] = float(observation.info["camera_height_m"])
    if send_pose:
        body["pose"] = [pose.x, pose.y, pose.yaw]
        body["level"] = pose.level
    if send_target:
        body["target"] = list(to_robot(pose, snippet.target.x, snippet.target.y))
        body["arrive_radius"] = snippet.arrive_radius
        if snippet.passage_segment is not None:
            body["passage_segment"] = [list(to_robot(pose, *p)) for p in snippet.passage_segment]
    return body


def parse_actions(
    reply: Any, *, where: str, allowed: Mapping[int, None] | None = None
) -> list[int]:
    """The action list of a reply, or :class:`BackendError` saying what is wrong with it."""
    if not isinstance(reply, dict):
        raise BackendError(f"{where}: malformed reply, expected a JSON object, got {_short(reply)}")
    if "action" not in reply:
        err = reply.get("error")
        extra = f" (server error: {err})" if err else ""
        raise BackendError(f"{where}: malformed reply, no 'action' field{extra}: {_short(reply)}")
    raw = reply["action"]
    if isinstance(raw, int) and not isinstance(raw, bool):
        raw = [raw]
    if not isinstance(raw, list) or not raw:
        raise BackendError(f"{where}: malformed reply, 'action' must be a non-empty list of ints")
    out: list[int] = []
    for a in raw:
        if isinstance(a, bool) or not isinstance(a, int):
            raise BackendError(f"{where}: malformed reply, action {_short(a)} is not an integer")
        ok = a in allowed if allowed is not None else 0 <= a <= MAX_ACTION
        if not ok:
            expect = sorted(allowed) if allowed is not None else f"0-{MAX_ACTION}"
            raise BackendError(f"{where}: out-of-range action {a} (expected {expect})")
        out.append(a)
    return out


def _short(v: Any, n: int = 120) -> str:
    s = repr(v)
    return s if len(s) <= n else s[: n - 3] + "..."
