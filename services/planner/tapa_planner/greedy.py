"""Greedy decoding that asks the grammar about one token, not the whole vocabulary.

llama.cpp's sampler chain applies a grammar to every one of the vocabulary's tokens (49,152 for
SmolLM2) before the greedy pick, on every step: a quarter of the decoding time. A tuned model's
best token is almost always one the grammar allows, and when it is, it is also the best allowed
token: so check the best token alone first, and run the grammar over the whole vocabulary only
when it is refused. The tokens are exactly the chain's (same ties: the first best id wins).
"""

from __future__ import annotations

import ctypes
from collections.abc import Generator, Sequence

import llama_cpp
import numpy as np

_TOKEN_DATA = np.dtype([("id", np.int32), ("logit", np.float32), ("p", np.float32)])


class GreedyGrammar:
    """One request's grammar state, checked token by token (a fresh llama.cpp grammar sampler)."""

    def __init__(self, vocab: llama_cpp.llama_vocab_p, grammar: llama_cpp.LlamaGrammar, n_vocab: int):
        self._sampler = llama_cpp.llama_sampler_init_grammar(
            vocab, grammar._grammar.encode("utf-8"), grammar._root.encode("utf-8")
        )
        if not self._sampler:
            raise ValueError("llama.cpp refused the plan grammar")
        self._one = (llama_cpp.llama_token_data * 1)()
        self._all = (llama_cpp.llama_token_data * n_vocab)()
        self._all_view = np.frombuffer(self._all, dtype=_TOKEN_DATA)
        self._all_view["id"] = np.arange(n_vocab, dtype=np.int32)
        self.full_passes = 0  # steps whose best token the grammar refused

    def _apply(self, data: ctypes.Array, size: int) -> None:
        candidates = llama_cpp.llama_token_data_array(
            data=ctypes.cast(data, llama_cpp.llama_token_data_p), size=size, selected=-1, sorted=False
        )
        llama_cpp.llama_sampler_apply(self._sampler, ctypes.byref(candidates))

    def choose(self, logits: np.ndarray) -> int:
        """The best token the grammar allows here; the grammar then moves past it."""
        token = int(np.argmax(logits))
        self._one[0].id, self._one[0].logit, self._one[0].p = token, float(logits[token]), 0.0
        self._apply(self._one, 1)
        if self._one[0].logit == -np.inf:
            self.full_passes += 1
            self._all_view["logit"] = logits
            self._apply(self._all, len(logits))
            token = int(np.argmax(self._all_view["logit"]))
        llama_cpp.llama_sampler_accept(self._sampler, token)
        return token

    def close(self) -> None:
        if self._sampler:
            llama_cpp.llama_sampler_free(self._sampler)
            self._sampler = None


def greedy_tokens(
    llm: llama_cpp.Llama, tokens: Sequence[int], grammar: GreedyGrammar | None
) -> Generator[int, None, None]:
    """Evaluate what of ``tokens`` is not in the context yet, then yield greedy tokens one by one.

    The context must already hold a prefix of ``tokens`` (``llm.n_tokens`` of them), as the
    planner's prefix cache leaves it; the rest is evaluated as one batch, as ``Llama.generate`` does.
    """
    n_vocab = llm.n_vocab()
    pending = list(tokens[llm.n_tokens :])
    try:
        while True:
            llm.eval(pending)
            logits = np.ctypeslib.as_array(llama_cpp.llama_get_logits_ith(llm.ctx, -1), shape=(n_vocab,))
            token = grammar.choose(logits) if grammar is not None else int(np.argmax(logits))
            yield token
            pending = [token]
    finally:
        if grammar is not None:
            grammar.close()
