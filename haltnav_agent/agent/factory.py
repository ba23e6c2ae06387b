"""Backward-compatible home of the session factory (now :mod:`haltnav_agent.agent.compose`)."""

from haltnav_agent.agent.compose import (
    SimSession,
    build_llm,
    build_monitor,
    build_policy,
    build_sim_session,
    default_start,
)

__all__ = [
    "SimSession",
    "build_llm",
    "build_monitor",
    "build_policy",
    "build_sim_session",
    "default_start",
]
