"""What constrained decoding needs to know about a vocabulary: token texts, masks and tries.

Pure numpy, no torch: the decoder works on logits as numpy arrays, so it can be tested with a
fake language model over a hand-made vocabulary.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["TokenTrie", "VocabIndex"]

BoolMask = npt.NDArray[np.bool_]


@dataclass
class TokenTrie:
    """Token sequences of a set of candidate strings, as a prefix tree.

    Attributes:
        children: Next token id to subtree.
        value: The candidate that ends here, if one does.
    """

    children: dict[int, TokenTrie] = field(default_factory=dict)
    value: str | None = None

    @classmethod
    def build(cls, sequences: Iterable[tuple[str, Sequence[int]]]) -> TokenTrie:
        """A trie over ``(candidate, token ids)`` pairs.

        Raises:
            ValueError: A candidate encodes to no tokens.
        """
        root = cls()
        for value, ids in sequences:
            if not ids:
                raise ValueError(f"candidate {value!r} encodes to no tokens")
            node = root
            for tok in ids:
                node = node.children.setdefault(tok, cls())
            node.value = value
        return root


def _json_string_safe(text: str) -> bool:
    # Inside a JSON string a quote, a backslash or a control character would need escaping.
    return bool(text) and all(c not in '"\\' and ord(c) >= 0x20 for c in text)


def _terminates_value(text: str) -> bool:
    stripped = text.lstrip()
    return bool(text) and (stripped == "" or stripped[0] in ",}]")


class VocabIndex:
    """Per-token texts of a vocabulary with the masks the constrained decoder uses.

    Args:
        texts: The decoded text of each token id (``""`` for ids that never appear in text).
        encode: Text to token ids, without special tokens.
        decode: Token ids to text.
        special_ids: Ids the decoder must never choose (control tokens).
        size: Length of the model's logits, if larger than ``texts`` (padded embeddings).
    """

    def __init__(
        self,
        texts: Sequence[str],
        encode: Callable[[str], list[int]],
        decode: Callable[[Sequence[int]], str],
        *,
        special_ids: Iterable[int] = (),
        size: int | None = None,
    ) -> None:
        n = max(size or 0, len(texts))
        self.size = n
        self.texts: list[str] = list(texts) + [""] * (n - len(texts))
        self.encode = encode
        self.decode = decode
        special = set(special_ids)
        usable = np.array([bool(t) and i not in special for i, t in enumerate(self.texts)])
        self.lengths = np.array([len(t) for t in self.texts], dtype=np.int64)
        self.string_safe: BoolMask = usable & np.array([_json_string_safe(t) for t in self.texts])
        self.quote_start: BoolMask = usable & np.array([t.startswith('"') for t in self.texts])
        # Tokens that end a string: the string's last characters (maybe none), the closing
        # quote, then anything ('"', '."', '.",'). BPE vocabularies merge the quote with its
        # neighbours, so this is how models end most strings; close_len is the part before it.
        heads = [t.split('"', 1)[0] if '"' in t else None for t in self.texts]
        self.closing: BoolMask = usable & np.array(
            [h is not None and (h == "" or _json_string_safe(h)) for h in heads]
        )
        self.close_len = np.array([len(h) if h else 0 for h in heads], dtype=np.int64)
        self.terminators: list[int] = [
            i for i, t in enumerate(self.texts) if usable[i] and _terminates_value(t)
        ]
        self.numeric_ids: list[int] = [
            i for i, t in enumerate(self.texts) if usable[i] and set(t) <= set("0123456789-.")
        ]
        self.digit_ids: list[int] = [i for i in self.numeric_ids if self.texts[i].isdigit()]
        self.dot_ids: list[int] = [i for i in self.numeric_ids if self.texts[i] == "."]
        self.quote_ids: list[int] = encode('"')

    @classmethod
    def from_tokenizer(cls, tokenizer: Any, size: int | None = None) -> VocabIndex:
        """Index a Hugging Face tokenizer (decoding each token after an anchor keeps spaces)."""
        n = len(tokenizer)
        anchor = tokenizer.encode("a", add_special_tokens=False)[:1]
        if anchor:
            base = tokenizer.decode(anchor)
            pairs = tokenizer.batch_decode([anchor + [i] for i in range(n)])
            texts = [p[len(base) :] if p.startswith(base) else p for p in pairs]
        else:
            texts = tokenizer.batch_decode([[i] for i in range(n)])
        special = set(getattr(tokenizer, "all_special_ids", []))
        special.update(getattr(tokenizer, "added_tokens_decoder", {}).keys())
        return cls(
            texts,
            lambda text: list(tokenizer.encode(text, add_special_tokens=False)),
            lambda ids: str(tokenizer.decode(list(ids))),
            special_ids=special,
            size=size,
        )

    @functools.lru_cache(maxsize=256)  # noqa: B019  (one index per loaded model, kept for its life)
    def trie(self, candidates: tuple[str, ...]) -> TokenTrie:
        """The token trie of these candidate texts (cached: tool names repeat every turn)."""
        return TokenTrie.build((c, self.encode(c)) for c in dict.fromkeys(candidates))
