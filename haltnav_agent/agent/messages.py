"""Backward-compatible home of the LLM message types (now in :mod:`haltnav_agent.messages`).

Code inside haltnav_agent imports :mod:`haltnav_agent.messages`; this module stays for users.
"""

from haltnav_agent.messages import (
    AssistantMessage,
    LLMResponse,
    LLMSettings,
    Message,
    SystemMessage,
    ToolCall,
    ToolResultMessage,
    ToolSpec,
    Usage,
    UserMessage,
    message_adapter,
)

__all__ = [
    "AssistantMessage",
    "LLMResponse",
    "LLMSettings",
    "Message",
    "SystemMessage",
    "ToolCall",
    "ToolResultMessage",
    "ToolSpec",
    "Usage",
    "UserMessage",
    "message_adapter",
]
