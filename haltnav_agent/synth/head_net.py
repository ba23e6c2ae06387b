"""Backward-compatible home of the halting head network (now :mod:`haltnav_agent.rvh.head_net`)."""

from haltnav_agent.rvh.head_net import HaltingHeadNet, HeadConfig

__all__ = ["HaltingHeadNet", "HeadConfig"]
