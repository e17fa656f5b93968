"""The greedy fast path (check the best token against the grammar first) decodes exactly what llama.cpp's chain does."""

from __future__ import annotations

import itertools

import pytest
from plannertest import LIVING_ROOM

from tapa_planner.greedy import GreedyGrammar, greedy_tokens
from tapa_planner.planner import Planner

KITCHEN = ["Apple", "Fridge", "CounterTop", "Plate", "Knife", "Sink", "Mug", "CoffeeMachine"]
TOKENS = 48


def _prompt(planner: Planner, instruction: str, objects: list[str]) -> list[int]:
    return planner.prefix_tokens + planner._tokens(planner.prompt.build(instruction, objects).request, first=False)


def _chain(planner: Planner, tokens: list[int], grammar) -> list[int]:
    planner._restore_prefix()
    generator = planner.llm.generate(tokens, temp=0.0, repeat_penalty=1.0, grammar=grammar)
    try:
        return list(itertools.islice(generator, TOKENS))
    finally:
        generator.close()


def _fast(planner: Planner, tokens: list[int], grammar) -> tuple[list[int], int]:
    planner._restore_prefix()
    checker = GreedyGrammar(planner._vocab, grammar, planner.llm.n_vocab()) if grammar is not None else None
    generator = greedy_tokens(planner.llm, tokens, checker)
    try:
        return list(itertools.islice(generator, TOKENS)), checker.full_passes if checker else 0
    finally:
        generator.close()


@pytest.mark.parametrize(
    "instruction, objects",
    [("I want to watch TV", LIVING_ROOM), ("Put the apple in the fridge", KITCHEN), ("Sing me a song", ["Mug"])],
)
@pytest.mark.parametrize("grammar", [True, False])
def test_fast_greedy_equals_the_sampler_chain(planner: Planner, instruction: str, objects: list[str], grammar: bool):
    tokens = _prompt(planner, instruction, objects)
    compiled = planner._grammar(tuple(objects), 15) if grammar else None
    fast, full_passes = _fast(planner, tokens, compiled)
    assert fast == _chain(planner, tokens, compiled)
    if grammar and instruction == "Sing me a song":
        assert full_passes > 0, "an off-task request must exercise the full-vocabulary fallback"


def test_the_grammar_is_enforced_when_the_best_token_is_refused(planner: Planner):
    """A one-object grammar must hold even where the model wants another word: every target is that object."""
    tokens = _prompt(planner, "Put the apple in the fridge", ["Mug"])
    fast, full_passes = _fast(planner, tokens, planner._grammar(("Mug",), 15))
    text = planner.llm.detokenize(fast).decode("utf-8", "replace")
    assert full_passes > 0
    assert "(Target:" in text and all(t.strip().startswith(("Mug", "person")) for t in text.split("Target:")[1:])
