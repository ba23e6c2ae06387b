"""Backward-compatible home of the monitor's value types (now in :mod:`haltnav_agent.types`).

Code inside haltnav_agent imports :mod:`haltnav_agent.types`; this module stays for users.
"""

from haltnav_agent.types import *  # noqa: F403
from haltnav_agent.types import __all__ as __all__
