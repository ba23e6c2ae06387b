"""Token estimates for backends that cannot count: about four characters per token.

Fakes and servers that omit ``usage`` use this, so token budgets can be tested and still bite
with any backend. It is an estimate of English-like text, not a tokenizer.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

from haltnav_agent.agent.codecs.openai import message_to_openai, tools_to_openai
from haltnav_agent.messages import AssistantMessage, Message, ToolSpec, Usage

__all__ = ["CHARS_PER_TOKEN", "estimate_tokens", "estimate_usage"]

CHARS_PER_TOKEN = 4


def estimate_tokens(text: str) -> int:
    """Tokens in ``text``, rounded up (0 for empty text)."""
    return -(-len(text) // CHARS_PER_TOKEN)


def estimate_usage(
    messages: Sequence[Message], tools: Sequence[ToolSpec], reply: AssistantMessage
) -> Usage:
    """Prompt tokens of the request (messages and tool schemas) and completion tokens of the reply.

    Tool-call arguments count towards the completion, as they do on real servers.
    """
    prompt = json.dumps([message_to_openai(m) for m in messages], ensure_ascii=False)
    if tools:
        prompt += json.dumps(tools_to_openai(tools), ensure_ascii=False)
    completion = json.dumps(message_to_openai(reply), ensure_ascii=False) if reply else ""
    return Usage(
        prompt_tokens=estimate_tokens(prompt), completion_tokens=estimate_tokens(completion)
    )
