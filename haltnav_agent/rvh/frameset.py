"""Old home of the frame-set generator, now :mod:`haltnav_agent.synth.frameset` (synth makes data).

The generator builds worlds with the composition layer, which sits above rvh, so this module
cannot import it: its names are resolved by name on first use (a plugin-style reference, as
the registry's), for code written against the old path. ``Approach`` is now ``Placement``.
"""

from __future__ import annotations

import importlib
from typing import Any

_HOME = "haltnav_agent.synth.frameset"
_NAMES = {
    "Approach": "Placement",
    "FrameSetSpec": "FrameSetSpec",
    "approaches": "approaches",
    "generate_frames": "generate_frames",
    "summarise": "summarise",
    "write_frame_set": "write_frame_set",
}


def __getattr__(name: str) -> Any:
    if name in _NAMES:
        return getattr(importlib.import_module(_HOME), _NAMES[name])
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
