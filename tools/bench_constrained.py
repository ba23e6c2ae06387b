"""In-house constrained decoding (``SchemaDecoder``) against llguidance, on the real SmolLM2-135M.

Three measurements, each for the in-house decoder and for llguidance (with and without its
fast-forward of forced tokens) in the same ``_TorchLM`` loop, greedy, one torch thread:

1. **Episodes**: the guided SmolLM2 episode of ``tests/test_agent_smollm2.py`` (and a second
   one), with the backend's decoder swapped. Per turn: wall time of ``complete`` (prompt render,
   prefill of what the prefix cache lacks, decoding), forward passes of the call, time outside
   the forward passes per generated token (the mask cost), and whether the call validates
   against the schema the turn offered. And how the episode ended.
2. **Calls**: each navigation tool forced after one fixed, prefilled prompt, plus the unguided
   case (``anyOf`` over all eight tools): tokens, forward passes, call time, mask time.
3. **Stress**: random logits instead of the model (``--stress`` samples per tool schema): how
   often each method closes a valid call within the token budget. This tests the mask, not the
   model.

    pip install llguidance   # only this script needs it
    python tools/bench_constrained.py                 # everything, ~10 min on one free core
    python tools/bench_constrained.py --skip-episodes --stress 50 --json

How llguidance is driven (there is no transformers integration): the HF tokenizer is wrapped
with ``llguidance.hf.from_tokenizer``; the call schema is ``{"name": {"const": tool},
"arguments": <parameters narrowed with the turn's allowed values>}`` (``anyOf`` over tools),
compiled with no flexible whitespace, ``", "`` / ``": "`` separators and ``coerce_one_of`` (it
refuses ``oneOf`` otherwise); the Hermes tags are
forced text around it, as the in-house decoder writes them. Because the engine caps strings by
characters, not tokens, free strings get ``maxLength`` at most ``--engine-max-chars`` (the
in-house decoder caps them at ``max_string_tokens`` = 32 tokens), and a call has
``--engine-budget`` tokens to close. Nothing here is asserted by tests.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import jsonschema
import numpy as np
import numpy.typing as npt

import haltnav_agent.agent.llm.transformers_llm as tllm
from haltnav_agent.agent.codecs.common import with_allowed_values
from haltnav_agent.agent.llm.constrained import CALL_SUFFIX, ConstrainedCall, SchemaDecoder
from haltnav_agent.agent.llm.vocab import VocabIndex
from haltnav_agent.errors import LLMError
from haltnav_agent.messages import LLMSettings, Message, ToolSpec

# ---- an llguidance decoder with the SchemaDecoder interface ----------------------------------


class _Engine:
    """The llguidance tokenizer and a grammar cache, built once per model."""

    def __init__(self, tokenizer: Any, n_vocab: int) -> None:
        import llguidance
        import llguidance.hf

        t0 = time.perf_counter()
        self.ll = llguidance
        self.tok = llguidance.hf.from_tokenizer(tokenizer, n_vocab=n_vocab)
        self.setup_s = time.perf_counter() - t0
        self.n_vocab = n_vocab
        self.grammars: dict[str, str] = {}
        self.compile_s: list[float] = []

    def matcher(self, schema: Mapping[str, Any]) -> Any:
        key = json.dumps(schema, sort_keys=True)
        t0 = time.perf_counter()
        if key not in self.grammars:
            self.grammars[key] = self.ll.LLMatcher.grammar_from_json_schema(
                dict(schema),
                defaults={
                    "whitespace_flexible": False,
                    "item_separator": ", ",
                    "key_separator": ": ",
                    # Without it llguidance refuses dispatch_snippet's "exactly one of
                    # target_passage or goal"; with it, oneOf is read as anyOf.
                    "coerce_one_of": True,
                },
            )
        m = self.ll.LLMatcher(self.tok, self.grammars[key], log_level=0)
        self.compile_s.append(time.perf_counter() - t0)
        if m.is_error():
            raise LLMError(f"llguidance refused the schema: {m.get_error()}")
        return m


def _cap_strings(schema: Any, max_chars: int) -> Any:
    """A copy of ``schema`` whose free strings have ``maxLength`` at most ``max_chars``."""
    if isinstance(schema, list):
        return [_cap_strings(s, max_chars) for s in schema]
    if not isinstance(schema, dict):
        return schema
    out = {k: _cap_strings(v, max_chars) for k, v in schema.items()}
    free = out.get("type") == "string" and "enum" not in out and "const" not in out
    if free:
        out["maxLength"] = min(int(out.get("maxLength", max_chars)), max_chars)
    return out


def call_schema(tools: Sequence[ToolSpec], names: Sequence[str], max_chars: int) -> dict[str, Any]:
    by = {t.name: t for t in tools}
    wrapped = [
        {
            "type": "object",
            "properties": {
                "name": {"const": n},
                "arguments": _cap_strings(by[n].parameters, max_chars),
            },
            "required": ["name", "arguments"],
            "additionalProperties": False,
        }
        for n in names
    ]
    return wrapped[0] if len(wrapped) == 1 else {"anyOf": wrapped}


class EngineDecoder:
    """One Hermes tool call with llguidance masks over a ``TokenLM`` (greedy or sampled)."""

    def __init__(
        self,
        lm: Any,
        vocab: VocabIndex,
        engine: _Engine,
        *,
        fast_forward: bool,
        budget: int,
        max_chars: int,
        temperature: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        import llguidance.numpy as lnp

        self.lnp = lnp
        self.lm, self.vocab, self.engine = lm, vocab, engine
        self.fast_forward, self.budget, self.max_chars = fast_forward, budget, max_chars
        self.temperature = temperature
        self.rng = rng or np.random.default_rng(0)
        self.mask_s = 0.0
        self.bitmask = lnp.allocate_token_bitmask(1, engine.n_vocab)

    def tool_call(
        self,
        prompt_ids: Sequence[int],
        tools: Sequence[ToolSpec],
        *,
        allowed_values: Mapping[str, Sequence[str]] | None = None,
        tool_choice: str = "auto",
    ) -> ConstrainedCall:
        narrowed = [with_allowed_values(t, allowed_values or {}) for t in tools]
        names = [tool_choice] if tool_choice in {t.name for t in tools} else [t.name for t in tools]
        m = self.engine.matcher(call_schema(narrowed, names, self.max_chars))
        head = self.vocab.encode("<tool_call>\n")
        pending, out, choices = [*prompt_ids, *head], list(head), 0
        logits: npt.NDArray[Any] | None = None
        while not m.is_stopped():
            t0 = time.perf_counter()
            ff = m.compute_ff_tokens() if self.fast_forward else []
            if ff:
                m.consume_tokens(ff)
                pending += ff
                out += ff
                self.mask_s += time.perf_counter() - t0
                continue
            self.mask_s += time.perf_counter() - t0
            if len(out) - len(head) >= self.budget:
                raise LLMError(f"llguidance: the call did not close within {self.budget} tokens")
            logits = self.lm.feed(pending)
            pending = []
            t0 = time.perf_counter()
            self.lnp.fill_next_token_bitmask(m, self.bitmask, 0)
            lg = np.asarray(logits, dtype=np.float32)[None, : self.engine.n_vocab].copy()
            self.lnp.apply_token_bitmask_inplace(lg, self.bitmask)
            if self.temperature <= 0:
                tok = int(np.argmax(lg[0]))
            else:
                z = (lg[0] - lg[0].max()) / self.temperature
                p = np.exp(z)
                tok = int(self.rng.choice(p.size, p=p / p.sum()))
            ok = m.consume_token(tok)
            self.mask_s += time.perf_counter() - t0
            choices += 1
            if not ok or m.is_error():
                raise LLMError(f"llguidance matcher error: {m.get_error()}")
            out.append(tok)
            pending.append(tok)
        text = self.vocab.decode(out)
        body = text[len("<tool_call>\n") :]
        obj = json.loads(body)
        tail = self.vocab.encode("\n" + CALL_SUFFIX.split("\n", 1)[1])
        return ConstrainedCall(
            status="ok",
            name=obj["name"],
            arguments=obj["arguments"],
            text=text + self.vocab.decode(tail),
            tokens=len(out) + len(tail),
            choices=choices,
        )


METHODS = ("in-house", "llguidance+ff", "llguidance")
# Per-token llguidance needs 5-10x the forward passes of the other two (see the calls section),
# so whole episodes compare the two contenders only.
EPISODE_METHODS = METHODS[:2]


# ---- timing wrappers -------------------------------------------------------------------------


class CountingLM:
    def __init__(self, inner: Any) -> None:
        self.inner, self.feeds, self.feed_s = inner, 0, 0.0

    def feed(self, ids: Sequence[int]) -> Any:
        t0 = time.perf_counter()
        r = self.inner.feed(ids)
        self.feed_s += time.perf_counter() - t0
        self.feeds += 1
        return r


@dataclass
class CallStat:
    method: str
    tool: str
    tokens: int
    feeds: int
    call_s: float
    feed_s: float
    valid: bool
    error: str = ""

    @property
    def mask_ms_per_token(self) -> float:
        return 1000 * (self.call_s - self.feed_s) / max(1, self.tokens)


@dataclass
class Recorder:
    method: str = "in-house"
    calls: list[CallStat] = field(default_factory=list)
    engine: _Engine | None = None
    budget: int = 128
    max_chars: int = 120
    methods: tuple[str, ...] = METHODS

    def factory(self) -> Any:
        rec = self

        class Decoder:
            """Stands in for SchemaDecoder inside TransformersLLM._complete."""

            def __init__(self, lm: Any, vocab: VocabIndex, **kw: Any) -> None:
                self.lm = CountingLM(lm)
                self.vocab, self.kw = vocab, kw

            def tool_call(
                self, prompt_ids: Sequence[int], tools: Sequence[ToolSpec], **kw: Any
            ) -> ConstrainedCall:
                return rec.run(self.lm, self.vocab, self.kw, prompt_ids, tools, kw)

        return Decoder

    def run(
        self,
        lm: CountingLM,
        vocab: VocabIndex,
        dkw: Mapping[str, Any],
        prompt_ids: Sequence[int],
        tools: Sequence[ToolSpec],
        kw: Mapping[str, Any],
    ) -> ConstrainedCall:
        t0 = time.perf_counter()
        name = "?"
        try:
            if self.method == "in-house":
                dec: Any = SchemaDecoder(lm, vocab, **dkw)
            else:
                assert self.engine is not None
                dec = EngineDecoder(
                    lm,
                    vocab,
                    self.engine,
                    fast_forward=self.method == "llguidance+ff",
                    budget=self.budget,
                    max_chars=self.max_chars,
                )
            call = dec.tool_call(prompt_ids, tools, **kw)
            name = call.name
            valid = _valid(call, tools, kw.get("allowed_values") or {})
            self.calls.append(
                CallStat(
                    self.method,
                    name,
                    call.tokens,
                    lm.feeds,
                    time.perf_counter() - t0,
                    lm.feed_s,
                    valid,
                )
            )
            return call
        except (LLMError, json.JSONDecodeError, KeyError) as e:
            self.calls.append(
                CallStat(
                    self.method,
                    name,
                    0,
                    lm.feeds,
                    time.perf_counter() - t0,
                    lm.feed_s,
                    False,
                    str(e),
                )
            )
            raise LLMError(str(e)) from None


def _valid(call: ConstrainedCall, tools: Sequence[ToolSpec], allowed: Mapping[str, Any]) -> bool:
    spec = next((t for t in tools if t.name == call.name), None)
    if spec is None:
        return False
    try:
        jsonschema.validate(call.arguments, with_allowed_values(spec, allowed).parameters)
    except jsonschema.ValidationError:
        return False
    return True


# ---- the three measurements --------------------------------------------------------------------


EPISODES = (("home_studio_loft", "toilet", "kitchen_area"), ("home_apartment", "kitchen", "study"))


def episodes(llm: Any, rec: Recorder, reps: int) -> list[dict[str, Any]]:
    from haltnav_agent.agent.compose import build_sim_session
    from haltnav_agent.agent.loop import LoopConfig
    from haltnav_agent.agent.navigator import NavigatorConfig

    rows = []
    real = tllm.SchemaDecoder
    try:
        for _ in range(reps):
            for map_name, goal, start in EPISODES:
                for method in [m for m in EPISODE_METHODS if m in rec.methods]:
                    rec.method, first = method, len(rec.calls)
                    tllm.SchemaDecoder = rec.factory()  # type: ignore[misc]
                    turn_s: list[float] = []
                    inner = llm.variant()

                    class Timed:
                        name = inner.name

                        def __init__(self, inner: Any, turn_s: list[float]) -> None:
                            self.inner, self.turn_s = inner, turn_s

                        def complete(
                            self, m: Sequence[Message], t: Sequence[ToolSpec], s: LLMSettings
                        ) -> Any:
                            t0 = time.perf_counter()
                            try:
                                return self.inner.complete(m, t, s)
                            finally:
                                self.turn_s.append(time.perf_counter() - t0)

                    cfg = NavigatorConfig(loop=LoopConfig(guided=True, max_iterations=30))
                    s = build_sim_session(map_name, llm=Timed(inner, turn_s), config=cfg)  # type: ignore[arg-type]
                    ep = s.navigator.run(goal, start=start)
                    calls = rec.calls[first:]
                    rows.append(
                        {
                            "episode": f"{map_name}:{goal}",
                            "method": method,
                            "status": ep.status,
                            "turns": len(turn_s),
                            "valid_calls": f"{sum(c.valid for c in calls)}/{len(calls)}",
                            "turn_s_median": round(statistics.median(turn_s), 3)
                            if turn_s
                            else None,
                            "episode_s": round(sum(turn_s), 2),
                            "fwd_per_call": round(statistics.mean(c.feeds for c in calls), 1)
                            if calls
                            else None,
                            "tokens_per_call": round(statistics.mean(c.tokens for c in calls), 1)
                            if calls
                            else None,
                            "mask_ms_per_token": round(
                                statistics.median(c.mask_ms_per_token for c in calls if c.tokens), 3
                            )
                            if any(c.tokens for c in calls)
                            else None,
                            "errors": sorted({c.error[:80] for c in calls if c.error}),
                        }
                    )
                    print("episode", json.dumps(rows[-1]), flush=True)
    finally:
        tllm.SchemaDecoder = real  # type: ignore[misc]
    return rows


def nav_tools_and_values(
    map_name: str = "home_studio_loft",
) -> tuple[list[ToolSpec], dict[str, Any]]:
    from haltnav_agent.agent.compose import build_sim_session
    from haltnav_agent.agent.loop import allowed_values
    from haltnav_agent.agent.tools import make_toolbox

    s = build_sim_session(map_name, llm="route", monitor="none")
    ctx = s.navigator.open_context(start="kitchen_area")
    values = allowed_values(ctx)
    area = ctx.robot_area()
    here = tuple(p.id for p in ctx.map.passages_of(area or ""))
    # A guided turn's narrowing: the robot's own doors.
    values.update({"target_passage": here, "passage_id": here})
    return list(make_toolbox().specs), values


def calls(llm: Any, rec: Recorder, reps: int) -> list[dict[str, Any]]:
    from haltnav_agent.messages import SystemMessage, UserMessage

    tools, values = nav_tools_and_values()
    msgs: list[Message] = [
        SystemMessage(content="You dispatch a mobile robot through a building map."),
        UserMessage(
            content="Go to the toilet. The robot is in the kitchen area; its passages are "
            + ", ".join(values["target_passage"])
            + ". Call one tool."
        ),
    ]
    settings = LLMSettings(allowed_values=values, tool_choice="required", max_tokens=256)
    prompt = llm.render_prompt(msgs, tools, settings)
    ids = llm._vocab.encode(prompt)
    torch, _ = tllm._require()
    torch.set_num_threads(1)
    base = tllm._TorchLM(llm._model, torch, llm.device, None)
    t0 = time.perf_counter()
    base.feed(ids)
    prefill_s = time.perf_counter() - t0
    rows: list[dict[str, Any]] = []
    cases = [(t.name, t.name) for t in tools] + [("auto (8 tools)", "auto")]
    for case, choice in cases:
        for method in [m for m in METHODS if m in rec.methods]:
            rec.method = method
            stats = []
            for _ in range(reps):
                # Back to the prefilled prompt: the cache object is shared and grows in place.
                base.cache.crop(len(ids) - base.cache.get_seq_length())
                lm = CountingLM(tllm._TorchLM(llm._model, torch, llm.device, base))
                kw = {"allowed_values": values, "tool_choice": choice}
                dkw = {"max_string_tokens": llm.max_string_tokens}
                text = ""
                try:
                    c = rec.run(lm, llm._vocab, dkw, ids, tools, kw)
                    text = json.dumps(c.arguments)[:90]
                except LLMError:
                    pass
                stats.append(rec.calls[-1])
            st = stats[len(stats) // 2]
            rows.append(
                {
                    "case": case,
                    "method": method,
                    "valid": all(s.valid for s in stats),
                    "tool": st.tool,
                    "tokens": st.tokens,
                    "fwd": st.feeds,
                    "call_ms": round(1000 * statistics.median(s.call_s for s in stats)),
                    "mask_ms_per_token": round(
                        statistics.median(s.mask_ms_per_token for s in stats), 3
                    ),
                    "args": text,
                    "error": st.error[:80],
                }
            )
            print("call", json.dumps(rows[-1]), flush=True)
    print("prefill_s", round(prefill_s, 2), "prompt_tokens", len(ids), flush=True)
    return rows


class RandomLM:
    def __init__(self, n: int, seed: int) -> None:
        self.n, self.rng = n, np.random.default_rng(seed)

    def feed(self, ids: Sequence[int]) -> npt.NDArray[np.float32]:
        return self.rng.normal(0.0, 3.0, self.n).astype(np.float32)


def stress(llm: Any, rec: Recorder, samples: int) -> list[dict[str, Any]]:
    tools, values = nav_tools_and_values()
    rows = []
    for t in [*tools, None]:
        for method in [m for m in METHODS[:2] if m in rec.methods]:
            rec.method = method
            ok = closed = 0
            ms = []
            for seed in range(samples):
                lm = CountingLM(RandomLM(llm._vocab.size, seed))
                choice = t.name if t is not None else "auto"
                t0 = time.perf_counter()
                try:
                    rec.run(
                        lm, llm._vocab, {"max_string_tokens": llm.max_string_tokens}, [], tools,
                        {"allowed_values": values, "tool_choice": choice},
                    )  # fmt: skip
                    closed += 1
                    ok += rec.calls[-1].valid
                except LLMError:
                    pass
                ms.append(1000 * (time.perf_counter() - t0))
            rows.append(
                {
                    "tool": t.name if t is not None else "auto",
                    "method": method,
                    "closed": f"{closed}/{samples}",
                    "valid": f"{ok}/{samples}",
                    "ms_per_call": round(statistics.median(ms), 1),
                    "errors": sorted({c.error[:100] for c in rec.calls[-samples:] if c.error}),
                }
            )
            print("stress", json.dumps(rows[-1]), flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3, help="repeats of each fixed-prompt call")
    ap.add_argument("--episode-reps", type=int, default=1)
    ap.add_argument("--stress", type=int, default=20, help="random-logit samples per schema")
    ap.add_argument("--engine-budget", type=int, default=128)
    ap.add_argument("--engine-max-chars", type=int, default=120)
    ap.add_argument("--skip-episodes", action="store_true")
    ap.add_argument("--methods", default=",".join(METHODS), help="comma-separated subset")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    out: dict[str, Any] = {"loadavg_before": os.getloadavg()}
    llm = tllm.TransformersLLM.from_smollm2(num_threads=1)
    out["load_s"] = round(llm.load().seconds, 2)
    t0 = time.perf_counter()
    VocabIndex.from_tokenizer(llm._tokenizer, size=llm._vocab.size)
    out["inhouse_vocab_index_s"] = round(time.perf_counter() - t0, 2)
    methods = tuple(m for m in args.methods.split(",") if m)
    if set(methods) - set(METHODS):
        raise SystemExit(f"--methods: choose from {', '.join(METHODS)}")
    engine = None
    if any(m.startswith("llguidance") for m in methods):
        import llguidance

        engine = _Engine(llm._tokenizer, llm._vocab.size)
        out["llguidance_tokenizer_s"] = round(engine.setup_s, 2)
        out["llguidance_version"] = getattr(llguidance, "__version__", "?")
    rec = Recorder(
        engine=engine,
        budget=args.engine_budget,
        max_chars=args.engine_max_chars,
        methods=methods,
    )
    out["stress"] = stress(llm, rec, args.stress) if args.stress else []
    out["calls"] = calls(llm, rec, args.reps)
    out["episodes"] = [] if args.skip_episodes else episodes(llm, rec, args.episode_reps)
    if engine is not None and engine.compile_s:
        out["llguidance_compile_ms_median"] = round(1000 * statistics.median(engine.compile_s), 2)
    out["loadavg_after"] = os.getloadavg()
    if args.json:
        print(json.dumps(out, indent=2))
        return
    for k in ("loadavg_before", "load_s", "inhouse_vocab_index_s", "llguidance_tokenizer_s"):
        print(k, out.get(k))
    for section in ("stress", "calls", "episodes"):
        print(f"\n## {section}")
        for r in out[section]:
            print("  " + ", ".join(f"{k}={v}" for k, v in r.items() if k not in ("args",)))
    print("\nllguidance_compile_ms_median", out.get("llguidance_compile_ms_median"))
    print("loadavg_after", out["loadavg_after"])


if __name__ == "__main__":
    main()
