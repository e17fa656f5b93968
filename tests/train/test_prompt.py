"""The tuner trains on exactly what the planner sends a tuned model (alpaca style, no few-shot)."""

import pytest

from tapa_shared.prompts import plan_prompt, prompt_segments

OBJECTS = ["CounterTop", "Mug", "CoffeeMachine", "TVStand"]


def test_shared_template_matches_the_planner_service():
    prompt = pytest.importorskip("tapa_planner.prompt", reason="the planner service is not installed")
    built = prompt.PromptBuilder("alpaca", ()).build(prompt.one_line("Make me a\n coffee."), OBJECTS)
    assert [t for t, _ in built.prefix] == [prompt_segments("Make me a\n coffee.", OBJECTS)[0]]
    assert [t for t, _ in built.request] == [prompt_segments("Make me a\n coffee.", OBJECTS)[1]]


def test_prompt_shape():
    text = plan_prompt("Make me a coffee.", OBJECTS)
    assert text.endswith("### Input:\ncounter top, mug, coffee machine, TV stand\n\n### Response:\n")
    assert "### Instruction:\nMake me a coffee.\n" in text
