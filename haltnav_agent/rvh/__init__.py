"""Reactive Visual Halting: the monitor (collision window + traversability scorers) and scorers.

The monitor, the depth scorer and the value types load with the package (numpy only); the other
scorers are listed in :data:`SCORERS` and imported when :func:`make_scorer` builds one.
"""

from haltnav_agent.rvh.depth_scorer import DepthGeometryScorer
from haltnav_agent.rvh.monitor import (
    MONITOR_KINDS,
    CollisionOnlyMonitor,
    HaltingMonitor,
    MonitorStats,
    NullMonitor,
    ScorerStats,
    make_monitor,
)
from haltnav_agent.rvh.scorers import SCORERS, make_scorer, make_scorers
from haltnav_agent.types import Continue, Decision, Halt, HaltKind, TraversabilityScore

__all__ = [
    "MONITOR_KINDS",
    "SCORERS",
    "CollisionOnlyMonitor",
    "Continue",
    "Decision",
    "DepthGeometryScorer",
    "Halt",
    "HaltKind",
    "HaltingMonitor",
    "MonitorStats",
    "NullMonitor",
    "ScorerStats",
    "TraversabilityScore",
    "make_monitor",
    "make_scorer",
    "make_scorers",
]
