"""Backward-compatible home of the LLM message types (now in :mod:`haltnav_agent.messages`).

Code inside haltnav_agent imports :mod:`haltnav_agent.messages`; this module stays for users.
"""

from haltnav_agent.messages import *  # noqa: F403
from haltnav_agent.messages import __all__ as __all__
