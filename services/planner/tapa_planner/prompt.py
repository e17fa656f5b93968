"""The planner's prompt styles: Alpaca by default, the model's chat template as an option.

The Alpaca text itself (header, rules, the request segment) is ``tapa_shared.prompts``, which
the tuner trains on too; this module adds what only the planner does with it: few-shot
examples (``examples.toml`` built in, or a user's file) and the chat style.

A prompt is a list of segments ``(text, special)``: template text may contain control
tokens (``<|im_start|>``), user text never does, so the two are tokenized apart and an
instruction cannot smuggle a control token in. The constant part (header, rules, few-shot
examples) comes first so that llama.cpp reuses its evaluated KV cache across requests.
"""

from __future__ import annotations

import json
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from llama_cpp.llama_chat_format import Jinja2ChatFormatter

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.goals import format_goal, parse_goal
from tapa_shared.plans import parse_plan, render_objects
from tapa_shared.prompts import RULES, goal_prompt_segments, one_line, prompt_segments

Segment = tuple[str, bool]  # (text, may contain control tokens)


@dataclass(frozen=True)
class Prompt:
    prefix: list[Segment]  # the same for every request: header, rules, examples
    request: list[Segment]  # this request's instruction and objects


STYLES = ("alpaca", "chat")


@dataclass(frozen=True)
class Example:
    instruction: str
    objects: tuple[str, ...]  # scene types, rendered with natural_name like a request's
    plan: str  # the response: in the plan format (or a goal, in the goals mode's examples), ending with Done


def _fields(item: object, where: str, answer: str) -> tuple[str, list[str], str]:
    """(instruction, objects, the answer: ``plan`` or ``goal``) of one example, their types checked."""
    if not isinstance(item, dict) or set(item) != {"instruction", "objects", answer}:
        what = "an example" if answer == "plan" else "a goal example"
        raise TapaError(ErrorCode.INVALID, f"{where}: {what} needs exactly instruction, objects and {answer}")
    instruction, objects, text = item["instruction"], item["objects"], item[answer]
    if not isinstance(instruction, str) or not isinstance(text, str) or not isinstance(objects, list):
        raise TapaError(ErrorCode.INVALID, f"{where}: instruction and {answer} are strings, objects a list of strings")
    if not instruction.strip() or not objects or not all(isinstance(o, str) and o.strip() for o in objects):
        raise TapaError(ErrorCode.INVALID, f"{where}: instruction and objects must not be empty")
    return instruction, objects, text


def _example(item: object, where: str) -> Example:
    instruction, objects, plan = _fields(item, where, "plan")
    parsed = parse_plan(plan, objects)
    if not parsed.steps or not parsed.done or parsed.unknown_targets or parsed.unparsable:
        raise TapaError(
            ErrorCode.INVALID,
            f"{where}: the plan must be 'Step N. ... (Target: ...)' lines over the listed objects, then Done "
            f"(unknown targets {parsed.unknown_targets}, unreadable lines {parsed.unparsable})",
        )
    return Example(one_line(instruction), tuple(objects), plan.strip())


def _goal_example(item: object, where: str) -> Example:
    """A goals-mode example: ``goal`` instead of ``plan``, checked by ``parse_goal`` against its objects."""
    instruction, objects, goal = _fields(item, where, "goal")
    try:
        parsed = parse_goal(goal, objects)
    except TapaError as exc:
        raise TapaError(ErrorCode.INVALID, f"{where}: {exc.message}") from None
    return Example(one_line(instruction), tuple(objects), format_goal(parsed))


def load_examples(path: str | Path, goals: bool = False) -> tuple[Example, ...]:
    """Few-shot examples from TOML (``[[example]]`` tables) or JSON (a list, or ``{"example": [...]}``);
    ``goals``: each with a ``goal`` (the goals mode's examples) instead of a ``plan``."""
    p = Path(path).expanduser()
    try:
        text = p.read_text()
        data = json.loads(text) if p.suffix == ".json" else tomllib.loads(text)
    except (OSError, ValueError) as exc:  # TOMLDecodeError and JSONDecodeError are ValueErrors
        raise TapaError(ErrorCode.INVALID, f"few-shot examples {p}: {exc}") from None
    items = data.get("example") if isinstance(data, dict) else data
    if not isinstance(items, list):
        raise TapaError(ErrorCode.INVALID, f"few-shot examples {p}: expected a list of examples under 'example'")
    read = _goal_example if goals else _example
    return tuple(read(item, f"{p} example {n + 1}") for n, item in enumerate(items))


def _builtin(name: str) -> Path:
    return Path(str(resources.files("tapa_planner").joinpath(name)))


# Checked like a user's file, so the built-in examples cannot drift from what a file may say.
BUILTIN_EXAMPLES = load_examples(_builtin("examples.toml"))
GOAL_EXAMPLES = load_examples(_builtin("goal_examples.toml"), goals=True)


def goal_prompt(instruction: str, objects: list[str], examples: tuple[Example, ...]) -> Prompt:
    """The goals mode's prompt (always the Alpaca layout): goal rules, ``examples`` as earlier blocks, the request."""
    prefix, request = goal_prompt_segments(instruction, objects)
    for ex in examples:
        prefix += goal_prompt_segments(ex.instruction, ex.objects)[1] + ex.plan + "\n\n"
    return Prompt([(prefix, False)], [(request, False)])


_SENTINEL = re.compile("\x1e(\\d+)\x1f")


class PromptBuilder:
    """Renders (instruction, objects) into segments, constant part first."""

    def __init__(
        self,
        style: str,
        examples: tuple[Example, ...],
        chat_template: str | None = None,
        bos_token: str = "",
        eos_token: str = "",
    ):
        if style not in STYLES:
            raise TapaError(ErrorCode.INVALID, f"prompt style {style!r} is unknown: use {' or '.join(STYLES)}")
        if style == "chat" and not chat_template:
            raise TapaError(ErrorCode.BAD_MODEL, "prompt = 'chat' needs a model with a chat template; use 'alpaca'")
        self.style = style
        self.examples = examples
        self._chat = (
            Jinja2ChatFormatter(chat_template, eos_token=eos_token, bos_token=bos_token) if style == "chat" else None
        )

    def build(self, instruction: str, objects: list[str]) -> Prompt:
        if self._chat is not None:
            return self._chat_prompt(instruction, objects)
        # Without examples this is exactly what a tuned model was trained on; examples go between
        # the constant prefix and the request, as earlier turns of the same template.
        prefix, request = prompt_segments(instruction, objects)
        for ex in self.examples:
            prefix += prompt_segments(ex.instruction, ex.objects)[1] + ex.plan + "\n\n"
        return Prompt([(prefix, False)], [(request, False)])

    @staticmethod
    def _user(instruction: str, objects: str) -> str:
        return f"Instruction: {instruction}\nInput: {objects}"

    def _chat_prompt(self, instruction: str, objects: list[str]) -> Prompt:
        contents = [RULES]
        roles = ["system"]
        for ex in self.examples:
            contents += [self._user(ex.instruction, render_objects(ex.objects)), ex.plan]
            roles += ["user", "assistant"]
        contents.append(self._user(instruction, render_objects(objects)))
        roles.append("user")
        # Render with sentinels in place of the contents, then split: template text may hold
        # control tokens, contents are tokenized as plain text.
        messages = [{"role": r, "content": f"\x1e{n}\x1f"} for n, r in enumerate(roles)]
        rendered = self._chat(messages=messages).prompt
        segments: list[Segment] = []
        for n, part in enumerate(_SENTINEL.split(rendered)):
            if n % 2:
                segments.append((contents[int(part)], False))
            elif part:
                segments.append((part, True))
        # Everything before the request's own content is the constant prefix.
        return Prompt(segments[: -2 if segments[-1][1] else -1], segments[-2 if segments[-1][1] else -1 :])
