"""The tuner trains on exactly what the planner sends a tuned model (alpaca style, no few-shot): the same
tokens, with the planner's llama.cpp tokenizer on one side and the tuner's transformers tokenizer on the other."""

import pytest

from tapa_shared.prompts import plan_prompt
from tapa_shared.schemas import PlanOptions, PlanRequest
from tapa_train import base, tune

OBJECTS = ["CounterTop", "Mug", "CoffeeMachine", "TVStand"]


@pytest.fixture(scope="module")
def tuned_planner():
    planner = pytest.importorskip("tapa_planner.planner", reason="the planner service is not installed")
    config = pytest.importorskip("tapa_planner.config")
    tuned = planner.Planner(config.PlannerConfig())
    yield tuned
    tuned.llm.close()


@pytest.fixture(scope="module")
def tokenizer():
    return base.load_tokenizer(tune.TuneConfig().base)


@pytest.mark.parametrize(
    ("instruction", "objects"),
    [
        ("Make me a\n coffee.", OBJECTS),
        # Spaces, accents and emoji are where two tokenizers of one vocabulary part ways.
        ("Put the  glass on the étagère 🍷.", ["Tassé", "🍷 Glass", 'Mug "A"', "Shelf"]),
    ],
)
def test_the_planner_sends_the_tokens_the_tuner_trains_on(tuned_planner, tokenizer, instruction, objects):
    request = PlanRequest(instruction=instruction, objects=objects, options=PlanOptions(max_tokens=16))
    reply = tuned_planner.plan(request)
    sent = tuned_planner.llm.input_ids[: reply.prompt_tokens].tolist()  # what llama.cpp evaluated
    ids, labels = tune.encode(tokenizer, instruction, objects, reply.raw)
    assert sent == [token for token, label in zip(ids, labels, strict=True) if label == -100]


def test_prompt_shape():
    text = plan_prompt("Make me a coffee.", OBJECTS)
    assert text.endswith("### Input:\ncounter top, mug, coffee machine, TV stand\n\n### Response:\n")
    assert "### Instruction:\nMake me a coffee.\n" in text
