"""Greedy decoding that asks the grammar about one token, not the whole vocabulary, and can go back.

llama.cpp's sampler chain applies a grammar to every one of the vocabulary's tokens (49,152 for
SmolLM2) before the greedy pick, on every step: a quarter of the decoding time. A tuned model's
best token is almost always one the grammar allows, and when it is, it is also the best allowed
token: so check the best token alone first, and run the grammar over the whole vocabulary only
when it is refused. The tokens are exactly the chain's (same ties: the first best id wins).

Verified decoding (``planner._Decoding``) takes back a step whose precondition fails: the
decoder rewinds to a token inside it, bans the token it chose there and decodes on. Each sampled
token keeps its best few raw candidates so the planner can tell where the model was least sure.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence

import llama_cpp
import numpy as np

_TOKEN_DATA = np.dtype([("id", np.int32), ("logit", np.float32), ("p", np.float32)])
_NO_TOP = (np.empty(0, np.int64), np.empty(0, np.float32))  # a token put back, not chosen: no alternatives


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

    def allows(self, token: int) -> bool:
        """Whether the grammar accepts ``token`` next (its state does not move)."""
        self._one[0].id, self._one[0].logit, self._one[0].p = token, 0.0, 0.0
        self._apply(self._one, 1)
        return self._one[0].logit != -np.inf

    def choose(self, logits: np.ndarray) -> int:
        """The best token the grammar allows here; the grammar then moves past it."""
        token = int(np.argmax(logits))
        if not self.allows(token):
            self.full_passes += 1
            self._all_view["logit"] = logits
            self._apply(self._all, len(logits))
            token = int(np.argmax(self._all_view["logit"]))
        self.accept(token)
        return token

    def reset(self, accepted: Sequence[int]) -> None:
        """Back to the state after ``accepted`` (the tokens sampled since the prompt)."""
        llama_cpp.llama_sampler_reset(self._sampler)
        for token in accepted:
            self.accept(token)

    def accept(self, token: int) -> None:
        llama_cpp.llama_sampler_accept(self._sampler, token)

    def close(self) -> None:
        if self._sampler:
            llama_cpp.llama_sampler_free(self._sampler)
            self._sampler = None


class GreedyDecoder:
    """Greedy tokens after a prompt, one per ``next()``; ``rewind`` takes tokens back and bans one.

    The context must already hold a prefix of the prompt (``llm.n_tokens`` of its tokens), as the
    planner's prefix cache leaves it; the rest is evaluated as one batch, as ``Llama.generate`` does.
    """

    def __init__(self, llm: llama_cpp.Llama, prompt: Sequence[int], grammar: GreedyGrammar | None, keep_top: int = 0):
        self.llm = llm
        self.grammar = grammar
        self.keep_top = keep_top
        self.tokens: list[int] = []  # sampled so far, in the context's order
        self.top: list[tuple[np.ndarray, np.ndarray]] = []  # per sampled token: best raw ids, their logits
        self._prompt = list(prompt)
        self._pending = self._prompt[llm.n_tokens :]
        self._n_vocab = llm.n_vocab()
        self._bans: dict[int, list[tuple[tuple[int, ...], int]]] = {}  # position -> (prefix, token) pairs

    def __iter__(self) -> GreedyDecoder:
        return self

    def __next__(self) -> int:
        self.llm.eval(self._pending)
        logits = np.ctypeslib.as_array(llama_cpp.llama_get_logits_ith(self.llm.ctx, -1), shape=(self._n_vocab,))
        banned = self._banned_here()
        if banned:
            logits = logits.copy()
            logits[banned] = -np.inf
        if self.keep_top:
            ids = np.argpartition(-logits, self.keep_top)[: self.keep_top]
            self.top.append((ids, logits[ids].copy()))
        token = self.grammar.choose(logits) if self.grammar is not None else int(np.argmax(logits))
        self.tokens.append(token)
        self._pending = [token]
        return token

    def _banned_here(self) -> list[int]:
        bans = self._bans.get(len(self.tokens))
        if not bans:
            return []
        prefix = tuple(self.tokens)
        return [token for before, token in bans if before == prefix]

    def alternatives(self, start: int, positions: set[int]) -> dict[int, tuple[int, float]]:
        """For each of ``positions`` (>= ``start``): (token, logit gap) of the best token the model
        could have taken there instead, among the ``keep_top`` it ranked highest, allowed by the
        grammar and not banned; positions without one are left out. The grammar ends where it was."""
        if self.grammar is not None:
            self.grammar.reset(self.tokens[:start])
        found: dict[int, tuple[int, float]] = {}
        for position in range(start, max(positions, default=start - 1) + 1):
            chosen = self.tokens[position]
            ids, logits = self.top[position]
            if position in positions and ids.size:
                prefix = tuple(self.tokens[:position])
                banned = {token for before, token in self._bans.get(position, []) if before == prefix}
                chosen_logit = float(logits[ids == chosen][0]) if (ids == chosen).any() else float(logits.max())
                for i in np.argsort(-logits, kind="stable"):
                    token = int(ids[i])
                    if token == chosen or token in banned or logits[i] == -np.inf:
                        continue
                    if self.grammar is None or self.grammar.allows(token):
                        found[position] = (token, chosen_logit - float(logits[i]))
                        break
            if self.grammar is not None:
                self.grammar.accept(chosen)
        if self.grammar is not None:
            self.grammar.reset(self.tokens)
        return found

    def rewind(self, keep: int, ban: int | None = None) -> None:
        """Forget the sampled tokens after the first ``keep``; with ``ban``, that token may not follow them."""
        if ban is not None:
            self._bans.setdefault(keep, []).append((tuple(self.tokens[:keep]), ban))
        self._pending = [self._cut(keep)]
        if self.grammar is not None:
            self.grammar.reset(self.tokens)

    def force(self, keep: int, tokens: Sequence[int]) -> None:
        """Forget the sampled tokens after the first ``keep`` and take ``tokens`` in their place (a line
        put back as it was first decoded); they are evaluated as one batch before the next token."""
        self._pending = [self._cut(keep), *tokens]
        self.tokens += tokens
        self.top += [_NO_TOP] * len(tokens)
        if self.grammar is not None:
            self.grammar.reset(self.tokens)

    def _cut(self, keep: int) -> int:
        """Drop the sampled tokens after the first ``keep``; return the last token left, which is
        evaluated again (alone, as it was the first time) to bring back the logits after it."""
        del self.tokens[keep:]
        del self.top[keep:]
        self.llm.n_tokens = len(self._prompt) + keep - 1
        return self.tokens[-1] if self.tokens else self._prompt[-1]

    def close(self) -> None:
        if self.grammar is not None:
            self.grammar.close()


def greedy_tokens(llm: llama_cpp.Llama, tokens: Sequence[int], grammar: GreedyGrammar | None) -> GreedyDecoder:
    """Greedy tokens after ``tokens`` (see ``GreedyDecoder``), for callers that only read them."""
    return GreedyDecoder(llm, tokens, grammar)
