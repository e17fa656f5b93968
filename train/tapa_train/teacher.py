"""Plans from a teacher LLM behind any OpenAI-compatible endpoint, with the paper's generation prompt.

For each object list the teacher gets the robot's rules (what the robot is, the atomic actions,
one action per step, the ``(Target: ...)`` check that every target is a listed object) and a few
samples, and writes one instruction and its plan. Requests are rate-limited; 429/5xx/timeouts
are retried with exponential backoff and then skipped (counted, retried on the next run).
Generation is resumable: every finished attempt is appended (fsynced) to the samples file or to
``<out>.attempts.jsonl`` under its key, and a rerun skips every key already there, so a crash at
sample 9000 resumes at 9000 with nothing generated twice or lost. Token use and cost accumulate
in ``<out>.stats.json``.
"""

from __future__ import annotations

import dataclasses
import json
import random
import re
import sys
import time
from collections.abc import Iterable
from pathlib import Path

from tapa_shared.plans import parse_plan, render_objects
from tapa_shared.schemas import ATOMIC_ACTIONS

from .augment import ObjectList
from .dataset import Appender, Sample

ROOM_WORDS = {"Kitchen": "kitchen", "LivingRoom": "living room", "Bedroom": "bedroom", "Bathroom": "bathroom"}

SYSTEM_PROMPT = (
    "You are a helpful assistant writing training data for a household robot. The robot stands in a {room} "
    "and can only interact with the objects in this list: {objects}. It has two hands and performs only these "
    "atomic actions: " + ", ".join(ATOMIC_ACTIONS) + ". Each step is exactly one atomic action, starts with the "
    "action word, and ends with (Target: ...) naming the objects it uses, written exactly as in the list "
    '(or "person" to hand something to the user). Check every target: if it is not in the list, the step is '
    "wrong. Never mention objects that are not in the list. Write a plan of at most 15 steps and end with Done."
)

FEW_SHOT = [
    (
        ["coffee machine", "counter top", "mug", "sink basin", "faucet"],
        "Kitchen",
        "Could you make me a cup of coffee?",
        "Step 1. Move to the mug (Target: mug)\nStep 2. Grasp the mug (Target: mug)\n"
        "Step 3. Move to the coffee machine (Target: coffee machine)\n"
        "Step 4. Place the mug in the coffee machine (Target: mug, coffee machine)\n"
        "Step 5. Press the button of the coffee machine to turn it on (Target: coffee machine)\nDone",
    ),
    (
        ["sofa", "television", "remote control", "floor lamp", "coffee table"],
        "LivingRoom",
        "I want to watch TV.",
        "Step 1. Move to the remote control (Target: remote control)\n"
        "Step 2. Grasp the remote control (Target: remote control)\n"
        "Step 3. Align the remote control with the television (Target: remote control, television)\n"
        "Step 4. Press the power button of the remote control to turn on the television "
        "(Target: remote control, television)\nDone",
    ),
]

USER_PROMPT = (
    "Objects in the {room}: {objects}.\nWrite one instruction a person could give in this room (a request, a "
    "command or a question) that can be done with these objects only, then its plan. Answer in this format:\n"
    "Instruction: <instruction>\nStep 1. <action> ... (Target: ...)\n...\nDone"
)


@dataclasses.dataclass
class TeacherConfig:
    base_url: str = "http://127.0.0.1:8000/v1"
    model: str = "teacher"
    api_key: str = ""
    requests_per_minute: float = 60.0
    retries: int = 4
    backoff_s: float = 1.0  # first retry wait; doubles each time, with jitter
    timeout_s: float = 120.0
    temperature: float = 0.7
    max_tokens: int = 400
    seed: int = 0
    price_prompt_per_1k: float = 0.0  # for cost accounting, in any currency
    price_completion_per_1k: float = 0.0


def messages(lst: ObjectList) -> list[dict]:
    """System rules, the few-shot samples as earlier turns, then the request for this list."""
    room, objects = ROOM_WORDS[lst.room], render_objects(lst.objects)
    msgs = [{"role": "system", "content": SYSTEM_PROMPT.format(room=room, objects=objects)}]
    for shot_objects, shot_room, instruction, plan in FEW_SHOT:
        shot = USER_PROMPT.format(room=ROOM_WORDS[shot_room], objects=", ".join(shot_objects))
        msgs.append({"role": "user", "content": shot})
        msgs.append({"role": "assistant", "content": f"Instruction: {instruction}\n{plan}"})
    msgs.append({"role": "user", "content": USER_PROMPT.format(room=room, objects=objects)})
    return msgs


_INSTRUCTION = re.compile(r"^\s*(?:\*\*)?instruction(?:\*\*)?\s*:\s*(.+?)\s*$", re.IGNORECASE | re.MULTILINE)
_STEP = re.compile(r"^\s*(?:[-*]\s*)?(?:step\s*)?\d{1,3}\s*[.:)]", re.IGNORECASE)


def parse_reply(text: str, lst: ObjectList, key: str, source: str) -> Sample | None:
    """A sample from the teacher's answer, or None when it has no instruction or no step.

    The plan text keeps the teacher's own step lines (so the filter sees any target it made up);
    ``steps`` holds the parsed form.
    """
    match = _INSTRUCTION.search(text)
    if not match:
        return None
    body = text[match.end() :]
    lines = []
    for line in body.splitlines():
        if re.match(r"^\s*done\b", line, re.IGNORECASE):
            break
        if _STEP.match(line):
            lines.append(line.strip())
    parsed = parse_plan("\n".join(lines), lst.objects)
    if not parsed.steps:
        return None
    return Sample(
        key=key,
        instruction=match.group(1).strip().strip('"'),
        input=render_objects(lst.objects),
        output="\n".join([*lines, "Done"]),
        scene=lst.scene,
        room=lst.room,
        source=source,
        family="teacher",
        objects=list(lst.objects),
        steps=parsed.steps,
    )


class RateLimiter:
    def __init__(self, per_minute: float):
        self.interval = 60.0 / per_minute if per_minute > 0 else 0.0
        self.next_at = 0.0

    def wait(self) -> None:
        now = time.monotonic()
        if now < self.next_at:
            time.sleep(self.next_at - now)
        self.next_at = max(now, self.next_at) + self.interval


class Retryable(Exception):
    pass


def _stats_path(out: Path) -> Path:
    return out.with_name(out.name + ".stats.json")


def generate(cfg: TeacherConfig, lists: Iterable[ObjectList], out: str | Path, client=None) -> dict:
    """Ask the teacher for one sample per object list not yet done; returns cumulative stats."""
    import httpx

    out = Path(out)
    stats_file = _stats_path(out)
    totals = {"requests": 0, "ok": 0, "garbage": 0, "skipped": 0, "retries": 0, "prompt_tokens": 0,
              "completion_tokens": 0, "cost": 0.0}  # fmt: skip
    if stats_file.exists():
        totals.update(json.loads(stats_file.read_text()))
    totals["skipped"] = 0  # skips are retried on each run; count this run's only
    source = f"teacher:{cfg.model}"
    headers = {"Authorization": f"Bearer {cfg.api_key}"} if cfg.api_key else {}
    own = client is None
    client = client or httpx.Client(base_url=cfg.base_url.rstrip("/"), timeout=cfg.timeout_s, headers=headers)
    limiter = RateLimiter(cfg.requests_per_minute)
    jitter = random.Random(cfg.seed)
    with Appender(out) as samples, Appender(out.with_name(out.name + ".attempts.jsonl")) as attempts:
        try:
            for n, lst in enumerate(lists):
                key = f"{lst.key}/teacher"
                if key in samples or key in attempts:
                    continue
                body = {
                    "model": cfg.model,
                    "messages": messages(lst),
                    "temperature": cfg.temperature,
                    "max_tokens": cfg.max_tokens,
                    "seed": cfg.seed + n,
                }
                reply = None
                for attempt in range(cfg.retries + 1):
                    limiter.wait()
                    totals["requests"] += 1
                    try:
                        r = client.post("/chat/completions", json=body)
                        if r.status_code == 429 or r.status_code >= 500:
                            raise Retryable(f"HTTP {r.status_code}")
                        reply = r
                        break
                    except (Retryable, httpx.TransportError) as exc:
                        if attempt == cfg.retries:
                            print(f"teacher: {key} skipped after {attempt + 1} tries: {exc}", file=sys.stderr)
                            break
                        totals["retries"] += 1
                        time.sleep(cfg.backoff_s * 2**attempt * (0.5 + jitter.random()))
                if reply is None:
                    totals["skipped"] += 1
                    continue
                text, usage = "", {}
                try:
                    data = reply.json()
                    text = data["choices"][0]["message"]["content"] or ""
                    usage = data.get("usage") or {}
                except (ValueError, KeyError, IndexError, TypeError):
                    text = ""
                pt, ct = int(usage.get("prompt_tokens", 0) or 0), int(usage.get("completion_tokens", 0) or 0)
                totals["prompt_tokens"] += pt
                totals["completion_tokens"] += ct
                totals["cost"] += pt / 1000 * cfg.price_prompt_per_1k + ct / 1000 * cfg.price_completion_per_1k
                sample = parse_reply(text, lst, key, source) if reply.status_code == 200 else None
                if sample is None:
                    totals["garbage"] += 1
                    attempts.append({"key": key, "status": "garbage", "http": reply.status_code, "raw": text[:2000]})
                else:
                    totals["ok"] += 1
                    samples.append(sample)
                stats_file.write_text(json.dumps(totals, indent=2))
        finally:
            stats_file.write_text(json.dumps(totals, indent=2))
            if own:
                client.close()
    return totals
