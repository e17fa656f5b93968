"""The OpenAI-compatible planner (the paper's GPT-3.5 row) against llama-cpp-python's own OpenAI server
(`python -m llama_cpp.server`) running the shipped SmolLM2 model as a real process."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import httpx
import pytest

from tapa_eval.judge import judge
from tapa_eval.planners import OpenAIPlanner
from tapa_eval.tasks import load_tasks
from tapa_shared import shipped_models
from tapa_shared.errors import ErrorCode, TapaError
from tapatest import ROOT, VENV_BIN, Processes, bus_env, free_port

VALIDATION = ROOT / "eval" / "tasks" / "validation.jsonl"


@pytest.fixture(scope="module")
def openai_url(tmp_path_factory):
    port = free_port()
    procs = Processes(tmp_path_factory.mktemp("llama-server"))
    args = [sys.executable, "-m", "llama_cpp.server", "--model", str(shipped_models.smollm2()), "--host", "127.0.0.1"]
    args += ["--port", str(port), "--n_ctx", "2048", "--n_threads", "1", "--seed", "0", "--verbose", "False"]
    proc = procs.start("llama-server", args, bus_env("tcp/127.0.0.1:1"))
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            assert proc.poll() is None, procs.log("llama-server")[-3000:]
            try:
                if httpx.get(f"{url}/v1/models", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.3)
        else:
            pytest.fail(f"llama_cpp.server did not come up: {procs.log('llama-server')[-3000:]}")
        yield url
    finally:
        procs.stop_all()


@pytest.fixture(scope="module")
def coffee_task():
    tasks, _ = load_tasks(VALIDATION)
    return next(t for t in tasks if t.id == "kit-21-01")


KITCHEN = ["CoffeeMachine", "CounterTop", "Cup", "Fridge", "Mug", "SinkBasin"]


@pytest.mark.parametrize("api", ["chat", "completions"])
def test_plans_from_an_openai_compatible_server_are_judged(openai_url, coffee_task, truth, api):
    planner = OpenAIPlanner(openai_url, "smollm2", api=api, seed=0, max_tokens=48)
    try:
        first = planner.plan(coffee_task, KITCHEN)
    finally:
        planner.close()
    # Repeats are not compared: llama.cpp's server reuses the cached prompt prefix, which changes the
    # float sums enough for greedy decoding to diverge (reproducibility is the endpoint's business).
    assert isinstance(first.plan, str) and first.plan.strip()
    assert first.completion_tokens > 0 and first.seconds > 0
    scene = truth("FloorPlan21")
    verdict = judge(coffee_task, first.plan, scene.objects, scene.room)  # whatever it wrote, judged, no crash
    assert verdict.plan_length + len(verdict.unparsable) > 0


def test_http_errors_are_tapa_errors(openai_url, coffee_task):
    wrong_path = OpenAIPlanner(f"{openai_url}/no/such/prefix", "smollm2", max_tokens=16)
    with pytest.raises(TapaError) as info:
        wrong_path.plan(coffee_task, KITCHEN)
    assert info.value.code == ErrorCode.INVALID and "404" in info.value.message
    nobody = OpenAIPlanner(f"http://127.0.0.1:{free_port()}", "smollm2", max_tokens=16)
    with pytest.raises(TapaError) as info:
        nobody.plan(coffee_task, KITCHEN)
    assert info.value.code == ErrorCode.UNAVAILABLE


def test_cli_runs_the_openai_row(openai_url, sim, router_endpoint, tmp_path):
    env = bus_env(router_endpoint, TAPA_EVAL_MAX_TOKENS="32")
    args = [str(VENV_BIN / "tapa-eval"), "run", "--tasks", str(VALIDATION), "--limit", "1", "--planner", "openai"]
    args += ["--openai-url", f"{openai_url}/v1", "--openai-model", "smollm2", "--json", "--out", str(tmp_path)]
    out = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["summary"]["n_tasks"] == 1 and res["run"]["planner"] == "smollm2 (OpenAI API)"
    assert all(not t["error"] for t in res["tasks"])
    down = subprocess.run(
        [*args[:-2], "--openai-url", f"http://127.0.0.1:{free_port()}"], env=env, capture_output=True, text=True
    )
    assert down.returncode == 1 and "no OpenAI-compatible server" in down.stderr and "Traceback" not in down.stderr
