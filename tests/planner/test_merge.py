"""The shipped tuned planner is loaded merged: one cached GGUF, numerically the runtime adapter."""

from __future__ import annotations

from pathlib import Path

import gguf
import llama_cpp
import numpy as np
import pytest

from tapa_planner.config import PlannerConfig
from tapa_planner.merge import merged_path
from tapa_planner.models import SHIPPED, TUNED_ADAPTER, load_model, model_file, shipped_adapter
from tapa_shared.prompts import plan_prompt

PROMPT = plan_prompt("I want to watch TV", ["Television", "RemoteControl", "Sofa"]) + "Step 1. Move to the"


def _next_logits(cfg: PlannerConfig) -> np.ndarray:
    model = load_model(cfg)
    llm = model.llm
    llm.eval(llm.tokenize(PROMPT.encode(), add_bos=True))
    logits = np.ctypeslib.as_array(llama_cpp.llama_get_logits_ith(llm.ctx, -1), shape=(llm.n_vocab(),)).copy()
    llm.close()
    return logits


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("models")


def test_the_default_loads_the_merged_copy_once(cache: Path) -> None:
    cfg = PlannerConfig(model_dir=str(cache))
    assert SHIPPED[cfg.model].adapter == TUNED_ADAPTER and cfg.merge_lora
    model = load_model(cfg)
    expected = merged_path(model_file(cfg), shipped_adapter(TUNED_ADAPTER), 1.0, cache)
    assert model.merged and model.path == expected and model.lora_path == shipped_adapter(TUNED_ADAPTER)
    assert not model.llm._lora_adapter, "a merged model must not apply the adapter a second time"
    assert model.model_id == "SmolLM2-135M-Instruct.Q4_1.gguf+tapa-smollm2-135m-lora.gguf"
    model.llm.close()
    made = expected.stat().st_mtime_ns
    load_model(cfg).llm.close()
    assert expected.stat().st_mtime_ns == made, "the merge is made once, then reused"
    reader = gguf.GGUFReader(expected)
    assert bytes(reader.fields["tapa.merged_adapter"].parts[-1]).decode() == TUNED_ADAPTER
    types = {t.name: t.tensor_type.name for t in reader.tensors}
    assert types["blk.18.ffn_down.weight"] == "Q8_0" and types["blk.0.ffn_down.weight"] == "Q4_1"


def test_merged_weights_compute_what_the_runtime_adapter_computes(cache: Path) -> None:
    merged = _next_logits(PlannerConfig(model_dir=str(cache)))
    runtime = _next_logits(PlannerConfig(merge_lora=False))
    untuned = _next_logits(PlannerConfig(model="smollm2-135m"))
    # Quantized activations make the two paths differ a little (as Q4_1 and its dequantized copy do);
    # the tuning itself moves the logits by far more, so a merge that lost or doubled it shows.
    assert np.abs(merged - runtime).max() < 1.5
    assert np.abs(untuned - runtime).max() > 4 * np.abs(merged - runtime).max()
    assert int(np.argmax(merged)) == int(np.argmax(runtime))


def test_merge_off_applies_the_adapter_at_run_time() -> None:
    model = load_model(PlannerConfig(merge_lora=False))
    assert not model.merged and model.llm._lora_adapter and model.path == model_file(PlannerConfig())
    model.llm.close()
