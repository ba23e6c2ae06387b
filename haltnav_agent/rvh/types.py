"""Backward-compatible home of the monitor's value types (now in :mod:`haltnav_agent.types`).

Code inside haltnav_agent imports :mod:`haltnav_agent.types`; this module stays for users.
"""

from haltnav_agent.types import (
    Continue,
    Decision,
    Halt,
    HaltKind,
    ScoreStatus,
    TraversabilityScore,
)

__all__ = ["Continue", "Decision", "Halt", "HaltKind", "ScoreStatus", "TraversabilityScore"]
