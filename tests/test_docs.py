"""The documentation runs as a newcomer pastes it: README.md's snippets, then docs/*.md's, on one real stack.

Every fenced block of README.md and docs/*.md says in its info string what it is:

- ```sh and ```python: commands. They run in order (README.md, then docs/*.md by name), in one
  directory, as one reader going through the documents in one shell would: README.md's first
  command block starts the stack (``tapa up``, access control on) and everything after it runs
  against that stack; ``tapa down`` comes at the end of the module;
- ```sh no-run and ```python no-run: shown, never run (``make demo`` stops every local stack,
  ``tapa down`` would end this one, other hosts, Docker, a cluster, runs of hours);
- ```text, ```toml, ```json, ```json5, ```yaml: data, not commands.

Anything else (a bare fence, ```bash, ```console, ...) fails ``test_every_block_says_what_it_is``,
so no block can go stale unseen.

The snippets keep what a user has: the bus on 7447, HTTP on 8080, the run directory ``.tapa``. This
module's stack listens on free ports (other tests run beside it) and the snippets reach it through
what the tools read, never through an edited snippet: ``TAPA_ROUTER_LISTEN``, ``TAPA_BUS_CONNECT``
and ``TAPA_GATEWAY_HTTP_PORT`` for ``tapa`` and the services, the login file ``tapa login create``
writes (it names the router the stack listens on) for Zenoh clients, and a curl configuration
(``CURL_HOME/.curlrc``: ``localhost:8080`` connects to the stack's port; ``fail-with-body``, so an
HTTP error fails the block) for curl. ``test_the_snippets_reach_this_stack`` checks that mapping.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tapatest import ROOT, VENV_BIN, free_port

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
# Documents whose links are checked too (their snippets are their parts' own business).
LINKED = [*DOCS, *sorted(ROOT.glob("*/README.md")), *sorted(ROOT.glob("*/*/README.md"))]
COMMANDS = {"sh", "python"}
DATA = {"text", "toml", "json", "json5", "yaml"}
NO_RUN = "no-run"
BLOCK_TIMEOUT_S = 600


@dataclass(frozen=True)
class Block:
    doc: Path
    line: int  # of the opening fence, 1-based
    info: str
    text: str

    @property
    def where(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"

    @property
    def language(self) -> str:
        return self.info.split()[0] if self.info else ""

    @property
    def runs(self) -> bool:
        return self.language in COMMANDS and NO_RUN not in self.info.split()[1:]


FENCE = re.compile(r"^(?P<indent> *)```(?P<info>.*)$")


def blocks(doc: Path) -> list[Block]:
    """The fenced blocks of ``doc``, in order (a fence may be indented, as in a list item)."""
    found: list[Block] = []
    lines = doc.read_text().splitlines()
    n = 0
    while n < len(lines):
        opening = FENCE.match(lines[n])
        n += 1
        if not opening:
            continue
        indent, start = opening["indent"], n
        while n < len(lines) and lines[n].rstrip() != f"{indent}```":
            n += 1
        if n == len(lines):
            raise AssertionError(f"{doc.relative_to(ROOT)}:{start}: a fenced block is never closed")
        body = [line.removeprefix(indent) for line in lines[start:n]]
        found.append(Block(doc, start, opening["info"].strip(), "\n".join(body) + "\n"))
        n += 1
    return found


ALL_BLOCKS = [b for doc in DOCS for b in blocks(doc)]
RUNNABLE = [b for b in ALL_BLOCKS if b.runs]


def prose(doc: Path) -> str:
    """``doc`` without its fenced blocks and inline code: the text links and references live in."""
    text, inside = [], False
    for line in doc.read_text().splitlines():
        if FENCE.match(line):
            inside = not inside
            continue
        if not inside:
            text.append(re.sub(r"`[^`]*`", "", line))
    return "\n".join(text)


def test_every_block_says_what_it_is() -> None:
    unknown = [
        f"{b.where}: ```{b.info}"
        for b in ALL_BLOCKS
        if b.language not in COMMANDS | DATA or (NO_RUN in b.info and b.language not in COMMANDS)
    ]
    assert not unknown, (
        "fenced blocks must be ```sh or ```python (run by this test), the same with ' no-run' (shown only), "
        f"or data ({', '.join(sorted(DATA))}): {unknown}"
    )


def _anchors(doc: Path) -> set[str]:
    """GitHub's anchors for the headings of ``doc``: lower case, punctuation dropped, spaces as dashes."""
    headings, inside = [], False
    for line in doc.read_text().splitlines():
        if FENCE.match(line):
            inside = not inside
        elif not inside and (heading := re.match(r"#{1,6} (.+)$", line)):
            headings.append(heading[1])
    return {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-") for h in headings}


LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


@pytest.mark.parametrize("doc", LINKED, ids=lambda d: str(d.relative_to(ROOT)))
def test_links_point_at_files_that_exist(doc: Path) -> None:
    broken = []
    for target in LINK.findall(prose(doc)):
        if re.match(r"[a-z]+:", target):
            continue  # a web address
        path, _, anchor = target.partition("#")
        file = (doc.parent / path).resolve() if path else doc
        if not file.exists():
            broken.append(target)
        elif anchor and file.suffix == ".md" and anchor not in _anchors(file):
            broken.append(f"{target} (no such heading)")
    assert not broken, f"{doc.relative_to(ROOT)}: links to nothing: {broken}"


@pytest.mark.parametrize("doc", DOCS, ids=lambda d: str(d.relative_to(ROOT)))
def test_docs_describe_the_product_not_its_issues(doc: Path) -> None:
    text = prose(doc)
    references = re.findall(r"(?i)\bissues? *#?\d+|(?<![\w&/])#\d+\b", text)
    assert not references, f"{doc.relative_to(ROOT)} names issues: {references}"


# --- the snippets, run -------------------------------------------------------------------------


@dataclass
class Reader:
    """A newcomer's shell: a directory of their own, the venv on PATH, this module's stack as the local one."""

    home: Path
    env: dict[str, str]
    endpoint: str
    http_port: int

    def run(self, block: Block) -> subprocess.CompletedProcess:
        if block.language == "python":
            args = [str(VENV_BIN / "python"), "-c", block.text]
        else:
            args = ["bash", "-e", "-o", "pipefail", "-c", block.text]
        return subprocess.run(
            args, cwd=self.home, env=self.env, capture_output=True, text=True, timeout=BLOCK_TIMEOUT_S
        )

    def sh(self, command: str, timeout: float = 60) -> subprocess.CompletedProcess:
        return subprocess.run(
            ["bash", "-c", command], cwd=self.home, env=self.env, capture_output=True, text=True, timeout=timeout
        )


def _reader(home: Path) -> Reader:
    endpoint, http_port = f"tcp/127.0.0.1:{free_port()}", free_port()
    curl_home = home.parent / "curl"
    home.mkdir()
    curl_home.mkdir()
    (curl_home / ".curlrc").write_text(
        "# The docs say localhost:8080; this stack's gateway listens elsewhere.\n"
        f'connect-to = "localhost:8080:127.0.0.1:{http_port}"\n'
        f'connect-to = "127.0.0.1:8080:127.0.0.1:{http_port}"\n'
        'noproxy = "*"\n'
        "fail-with-body\n"
    )
    # The checkout's task files, which the evaluation snippets name by their path in the repository.
    (home / "eval").symlink_to(ROOT / "eval")
    inherited = {k: v for k, v in os.environ.items() if not k.startswith("TAPA_") and "proxy" not in k.lower()}
    env = {
        **inherited,
        "PATH": f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}",
        "VIRTUAL_ENV": str(VENV_BIN.parent),
        "CURL_HOME": str(curl_home),
        "TAPA_ROUTER_LISTEN": endpoint,
        "TAPA_BUS_CONNECT": endpoint,
        "TAPA_GATEWAY_HTTP_PORT": str(http_port),
    }
    return Reader(home, env, endpoint, http_port)


def _report(block: Block, out: subprocess.CompletedProcess) -> str:
    return (
        f"{block.where} exited {out.returncode}:\n{block.text}"
        f"--- stdout ---\n{out.stdout[-3000:]}\n--- stderr ---\n{out.stderr[-3000:]}"
    )


STACK_UP = RUNNABLE[0]


@pytest.fixture(scope="module")
def reader(tmp_path_factory) -> Iterator[Reader]:
    """README.md's first command block, run: the stack every later block uses."""
    assert STACK_UP.doc.name == "README.md" and STACK_UP.text.startswith("tapa up"), (
        f"README.md's first command block must start the stack with 'tapa up', not: {STACK_UP.text!r}"
    )
    me = _reader(tmp_path_factory.mktemp("newcomer") / "checkout")
    try:
        up = me.run(STACK_UP)
        assert up.returncode == 0, _report(STACK_UP, up)
        yield me
    finally:
        down = me.sh("tapa down")
    assert down.returncode == 0, f"tapa down: {down.stderr}"


@pytest.mark.timeout(BLOCK_TIMEOUT_S)
def test_the_snippets_reach_this_stack(reader: Reader) -> None:
    status = reader.sh("tapa status --json")
    assert status.returncode == 0, status.stderr
    alive = json.loads(status.stdout)["alive"]
    assert alive["gateway"] and all(alive[s] for s in ("router", "sim", "detector", "explorer", "planner")), alive
    supervised = {p["instance"] for p in json.loads(status.stdout)["supervised"]} - {""}
    assert set(alive["gateway"]) <= supervised, "'tapa status' saw another stack's gateway"
    health = reader.sh("curl -s localhost:8080/healthz")
    assert health.returncode == 0, health.stderr
    assert json.loads(health.stdout)["services"]["planner"] == alive["planner"], "curl reached another gateway"


@pytest.mark.timeout(BLOCK_TIMEOUT_S)
@pytest.mark.parametrize("block", RUNNABLE, ids=lambda b: b.where)
def test_snippet(reader: Reader, block: Block) -> None:
    if block is STACK_UP:
        return  # run by the fixture, which fails with its output when it fails
    out = reader.run(block)
    assert out.returncode == 0, _report(block, out)


def test_the_zenoh_logins_name_this_stacks_router(reader: Reader) -> None:
    """The README's Zenoh client logs in with the file `tapa login create` wrote: it must name this router."""
    logins = sorted((reader.home / ".tapa" / "logins").glob("*.json5"))
    assert logins, "no login was created by the snippets (README: tapa login create robot)"
    for login in logins:
        text = login.read_text()
        assert reader.endpoint in text and ":7447" not in text, f"{login.name} does not name {reader.endpoint}"
