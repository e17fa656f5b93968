"""Grounded decoding: a GBNF grammar per object list, so a plan cannot name an absent object.

Shape (for max_steps = 3)::

    root   ::= step1
    step1  ::= "Step 1. " body "\\n" (step2 | "Done")
    step2  ::= "Step 2. " body "\\n" (step3 | "Done")
    step3  ::= "Step 3. " body "\\n" "Done"
    body   ::= action words " (Target: " target (", " target)? ")"
    action ::= "Grasp" | "Release" | ... | "Move"
    words  ::= (" " word){1,12}
    word   ::= [A-Za-z'] [A-Za-z'-]{0,15}
    target ::= "television" | "remote control" | ... | "person"

Steps are numbered by the grammar itself and bounded by ``max_steps``; free text is a
bounded number of bounded words without parentheses or digits, so decoding always
terminates and the target clause is always the one the parser reads.
"""

from __future__ import annotations

from collections.abc import Sequence

import llama_cpp

from tapa_shared.errors import ErrorCode, TapaError
from tapa_shared.plans import DONE, PERSON
from tapa_shared.schemas import ATOMIC_ACTIONS

MAX_TARGETS = 2
WORD_CHARS = 16

_ESCAPES = {'"': '\\"', "\\": "\\\\", "\n": "\\n", "\r": "\\r", "\t": "\\t"}


def literal(text: str) -> str:
    """``text`` as a GBNF string literal: quotes, backslashes and non-ASCII escaped."""
    out = []
    for ch in text:
        if ch in _ESCAPES:
            out.append(_ESCAPES[ch])
        elif " " <= ch <= "~":
            out.append(ch)
        elif ord(ch) <= 0xFFFF:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(f"\\U{ord(ch):08X}")
    return '"' + "".join(out) + '"'


def plan_grammar(names: Sequence[str], max_steps: int, max_words: int) -> str:
    """GBNF text for plans of 1..max_steps steps whose targets are ``names`` (natural names) or person."""
    if not names:
        raise TapaError(ErrorCode.INVALID, "a plan grammar needs at least one object name")
    targets = list(dict.fromkeys([*names, PERSON]))
    lines = ["root ::= step1"]
    for n in range(1, max_steps + 1):
        after = f"(step{n + 1} | {literal(DONE)})" if n < max_steps else literal(DONE)
        lines.append(f'step{n} ::= {literal(f"Step {n}. ")} body "\\n" {after}')
    more_targets = f'(", " target){{0,{MAX_TARGETS - 1}}}'
    lines += [
        f'body ::= action words " (Target: " target {more_targets} ")"',
        "action ::= " + " | ".join(literal(a) for a in ATOMIC_ACTIONS),
        f'words ::= (" " word){{1,{max_words}}}',
        f"word ::= [A-Za-z'] [A-Za-z'-]{{0,{WORD_CHARS - 1}}}",
        "target ::= " + " | ".join(literal(t) for t in targets),
    ]
    return "\n".join(lines) + "\n"


def compile_grammar(vocab: llama_cpp.llama_vocab_p, text: str) -> llama_cpp.LlamaGrammar:
    """Check ``text`` with llama.cpp's own parser (a bad grammar must be an error, not a null sampler)."""
    sampler = llama_cpp.llama_sampler_init_grammar(vocab, text.encode("utf-8"), b"root")
    if not sampler:
        raise TapaError(ErrorCode.INTERNAL, "llama.cpp rejected the generated plan grammar (see the log)")
    llama_cpp.llama_sampler_free(sampler)
    return llama_cpp.LlamaGrammar.from_string(text, verbose=False)
