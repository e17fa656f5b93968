"""The teacher path against llama-cpp-python's own OpenAI-compatible server running the shipped
SmolLM2, and its failure handling against a deliberately misbehaving local endpoint (fake)."""

import http.server
import json
import sys
import threading

import httpx
import pytest

from tapa_train import augment, base, dataset, teacher
from tapatest import free_port, wait_until

pytest.importorskip("llama_cpp.server", reason="llama-cpp-python[server] extras are not installed")
# Real server and model on a possibly shared machine: a generous timeout (no timing asserts).
pytestmark = pytest.mark.timeout(1200)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    import subprocess

    port = free_port()
    log = open(tmp_path_factory.mktemp("server") / "server.log", "wb")
    cmd = [sys.executable, "-m", "llama_cpp.server", "--model", str(base.shipped_gguf()), "--host", "127.0.0.1",
           "--port", str(port), "--n_ctx", "2048", "--model_alias", "smollm2"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)

    def up():
        try:
            return httpx.get(f"http://127.0.0.1:{port}/v1/models", timeout=1).status_code == 200
        except httpx.HTTPError:
            return False

    try:
        assert wait_until(up, timeout=300, step=0.5), "llama_cpp.server did not come up"
        yield f"http://127.0.0.1:{port}/v1"
    finally:
        proc.terminate()
        proc.wait(20)
        log.close()


def lists(n: int):
    """The first n of a fixed spread of lists over the room types (lists(3) is a prefix of lists(4))."""
    return list(augment.expand(80, seed=0))[::20][:n]


def test_teacher_end_to_end_and_resume(server, tmp_path):
    cfg = teacher.TeacherConfig(base_url=server, model="smollm2", max_tokens=160, requests_per_minute=600)
    out = tmp_path / "teacher.jsonl"
    stats = teacher.generate(cfg, lists(3), out)
    assert stats["requests"] == 3 and stats["skipped"] == 0
    assert stats["ok"] + stats["garbage"] == 3
    assert stats["prompt_tokens"] > 300 and stats["completion_tokens"] > 0
    written = list(dataset.read(out)) if out.exists() else []
    assert len(written) == stats["ok"]
    for s in written:
        assert s.source == "teacher:smollm2" and s.steps and s.output.endswith("Done")
    # resume: every list already has an outcome, so nothing is asked again
    again = teacher.generate(cfg, lists(3), out)
    assert again["requests"] == 3 and again["ok"] + again["garbage"] == 3
    # one more list: only that one is asked for
    more = teacher.generate(cfg, lists(4), out)
    assert more["requests"] == 4


class _Misbehaving(http.server.BaseHTTPRequestHandler):
    """First request 429, then garbage JSON, then a reply without the expected fields, then a good one."""

    calls = 0

    def do_POST(self):
        type(self).calls += 1
        self.rfile.read(int(self.headers["Content-Length"]))
        n = type(self).calls
        if n == 1:
            self.send_response(429)
            self.end_headers()
            return
        body = b"not json at all" if n == 2 else json.dumps({"nothing": True}).encode()
        if n >= 4:
            text = "Instruction: Turn on the light.\nStep 1. Press the light switch (Target: light switch)\nDone"
            body = json.dumps({"choices": [{"message": {"content": text}}],
                               "usage": {"prompt_tokens": 10, "completion_tokens": 5}}).encode()  # fmt: skip
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):
        pass


def test_fake_endpoint_rate_limit_garbage_and_skip(tmp_path):
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Misbehaving)
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{srv.server_port}/v1"
        cfg = teacher.TeacherConfig(base_url=url, retries=2, backoff_s=0.01, requests_per_minute=0,
                                    price_prompt_per_1k=1.0, price_completion_per_1k=2.0)  # fmt: skip
        with_lights = [x for x in augment.expand(80, seed=0) if "LightSwitch" in x.objects][:3]
        stats = teacher.generate(cfg, with_lights, tmp_path / "t.jsonl")
        # list 1: 429 then garbage (counted, recorded); list 2: no choices (garbage); list 3: good
        assert stats["retries"] == 1 and stats["garbage"] == 2 and stats["ok"] == 1
        assert stats["cost"] == pytest.approx(10 / 1000 * 1.0 + 5 / 1000 * 2.0)
        attempts = (tmp_path / "t.jsonl.attempts.jsonl").read_text().splitlines()
        assert len(attempts) == 2
    finally:
        srv.shutdown()
    # endpoint gone: backoff, then skip with a count (and no record, so a later run retries it)
    cfg.base_url = f"http://127.0.0.1:{free_port()}/v1"
    more = [x for x in augment.expand(80, seed=0) if "LightSwitch" in x.objects][3:5]
    stats = teacher.generate(cfg, more, tmp_path / "t.jsonl")
    assert stats["skipped"] == 2
