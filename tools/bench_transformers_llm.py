"""Load time and per-turn latency of TransformersLLM with the real SmolLM2-135M-Instruct.

Usage: python tools/bench_transformers_llm.py [--threads N] [--turns 5] [--cold] [--json]

--cold converts the GGUF into a fresh temporary cache first (the one-time ~16 s dequantisation
plus the safetensors copy); otherwise the normal cache is used (converted on first use).
Reports the machine's load average too: on shared cores the numbers move a lot with it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time

from haltnav_agent.agent.llm.transformers_llm import TransformersLLM
from haltnav_agent.messages import (
    LLMSettings,
    Message,
    SystemMessage,
    ToolResultMessage,
    ToolSpec,
    UserMessage,
)

PASSAGES = ("p_E1_F2_07", "p_F2_kitchen", "p_hall_3")
TOOLS = (
    ToolSpec(
        name="get_route",
        description="The best route from the robot to a goal.",
        parameters={
            "type": "object",
            "properties": {"goal": {"type": "string"}},
            "required": ["goal"],
        },
    ),
    ToolSpec(
        name="dispatch_snippet",
        description="Send the robot through one passage of its current area.",
        parameters={
            "type": "object",
            "properties": {
                "instruction": {"type": "string", "minLength": 1, "maxLength": 120},
                "target_passage": {"anyOf": [{"type": "string"}, {"type": "null"}]},
            },
            "required": ["instruction"],
        },
    ),
    ToolSpec(
        name="invalidate_passage",
        description="Mark a passage blocked.",
        parameters={
            "type": "object",
            "properties": {"passage_id": {"type": "string"}, "reason": {"type": "string"}},
            "required": ["passage_id"],
        },
    ),
)


def run_turns(llm: TransformersLLM, turns: int, settings: LLMSettings) -> list[dict[str, float]]:
    history: list[Message] = [
        SystemMessage(content="You dispatch a mobile robot through a building map."),
        UserMessage(content=f"Go to the kitchen. Passages here: {', '.join(PASSAGES)}."),
    ]
    rows = []
    for _ in range(turns):
        start = time.perf_counter()
        resp = llm.complete(history, TOOLS, settings)
        rows.append(
            {
                "seconds": time.perf_counter() - start,
                "prompt_tokens": resp.usage.prompt_tokens,
                "completion_tokens": resp.usage.completion_tokens,
            }
        )
        history.append(resp.message)
        for call in resp.message.tool_calls:
            history.append(ToolResultMessage(tool_call_id=call.id, name=call.name, content="ok"))
        if not resp.message.tool_calls:
            history.append(UserMessage(content="Call a tool."))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--turns", type=int, default=5)
    ap.add_argument("--cold", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out: dict[str, object] = {"loadavg_before": os.getloadavg()[0], "threads": args.threads}
    with tempfile.TemporaryDirectory() as tmp:
        kwargs: dict[str, object] = {"num_threads": args.threads}
        if args.cold:
            kwargs["cache_dir"] = tmp
            cold = TransformersLLM.from_smollm2(**kwargs).load()  # type: ignore[arg-type]
            out["convert_s"] = round(cold.seconds, 2)
        llm = TransformersLLM.from_smollm2(**kwargs)  # type: ignore[arg-type]
        report = llm.load()
        out["load_s"] = round(report.seconds, 2)
        out["load_status"] = report.status
        settings = LLMSettings(
            allowed_values={"passage_id": PASSAGES, "target_passage": PASSAGES}, max_tokens=96
        )
        constrained = run_turns(llm, args.turns, settings)
        free = run_turns(llm.variant(constrained=False, max_new_tokens=48), 2, settings)
    out["constrained_first_s"] = round(constrained[0]["seconds"], 2)
    out["constrained_next_median_s"] = round(
        statistics.median(r["seconds"] for r in constrained[1:] or constrained), 2
    )
    out["constrained_completion_tokens"] = [int(r["completion_tokens"]) for r in constrained]
    out["prompt_tokens"] = [int(r["prompt_tokens"]) for r in constrained]
    out["free_s_per_token"] = round(
        sum(r["seconds"] for r in free) / max(1, sum(r["completion_tokens"] for r in free)), 3
    )
    out["loadavg_after"] = os.getloadavg()[0]
    if args.json:
        print(json.dumps(out))
    else:
        for key, value in out.items():
            print(f"{key:32s} {value}")


if __name__ == "__main__":
    main()
