"""Docs that run: every code block of README.md and docs/*.md tagged python, console, bash, sh or
shell is executed, one pytest case per block (id ``file:line`` of the opening fence).

How a block is run
------------------
* Each document gets ONE temporary working directory, and its blocks run in it in document order,
  so a page reads like one session (``twinlift run`` writes ``out/...``, a later block views it).
  Running a single block (``-k guide.md:150``) first runs the blocks before it in that document.
* ``python`` blocks: the block alone, in a fresh ``sys.executable`` subprocess (so every block must
  import what it uses), with that directory as the working directory.
* ``bash``/``sh``/``shell`` blocks: the whole block as one bash script (``set -euo pipefail``;
  a leading ``$ `` is stripped from each line; bash itself ignores `` # `` comments), with the
  venv's ``bin`` first on ``PATH`` so ``twinlift`` is this checkout's entry point. Output is not
  checked: these blocks show commands only.
* ``console`` blocks: a line starting with ``$ `` is a command (a trailing ``\\`` continues it on
  the next line); the lines after it, up to the next ``$ `` line, are its expected standard
  output. Every command must exit 0. A command with no lines after it is checked for its exit
  status only. Expected output is compared line by line with the actual standard output
  (standard error, where progress bars and warnings go, is not compared):

  - a line that is exactly ``...`` matches any number of lines (also none);
  - ``...`` inside a line matches any text;
  - runs of white space compare equal to one space (column widths follow the numbers);
  - integers must be equal; a number with a decimal point or an exponent matches if it differs
    by at most one unit of its last printed digit or by 0.1 % (relative), whichever is larger.
    0.1 % is the cross-machine spread docs/reliability.md measured for final errors that sit near
    round-off (e.g. ``|e_qr| ~ 1e-11``); ordinary numbers are compared to their printed digits.

Commands that are not run are listed in ``NOT_RUN`` below, each with its reason and where the same
thing is covered; nothing else is skipped.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUNNABLE = {"python", "console", "bash", "sh", "shell"}
BIN = Path(sys.executable).parent  # the venv's bin: `twinlift` is BIN / "twinlift"
TIMEOUT_S = 600  # a hang guard only: every block takes seconds

#: Commands of doc blocks that the suite does not run, with the reason and where the same thing is
#: covered. Matched against the whole command line without its trailing `# comment`.
NOT_RUN = {
    # builds .venv and runs `twinlift reproduce --out out/reproduce`; the venv exists already and
    # README.md's console block `$ twinlift reproduce --out out/reproduce` runs (and checks the
    # output of) the same command
    "make demo": ("creates a venv; runs `twinlift reproduce`", "twinlift reproduce"),
    # runs the whole test suite, this file included: it would recurse
    "make test": ("runs the test suite itself (recursion)", None),
    "make test-stress": ("runs the test suite itself (recursion)", None),
    # minutes of benchmarks on a shared machine; benchmarks/ has its own smoke tests
    "make bench": ("runs the benchmarks for minutes", None),
}
#: Command prefixes never run: installing packages would change the venv the suite runs in (and
#: needs the network); the venv is installed already, from the same pyproject.toml.
NOT_RUN_PREFIXES = ("pip install", "python -m pip install")

_FENCE = re.compile(r"^(?P<indent>[ \t]*)(?P<fence>`{3,}|~{3,})[ \t]*(?P<info>[^`]*?)[ \t]*$")


@dataclass(frozen=True)
class Block:
    """One fenced code block: document, 1-based line of the opening fence, language, text."""

    doc: Path
    line: int
    lang: str
    text: str

    @property
    def id(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"


def fenced_blocks(doc: Path) -> list[Block]:
    """All fenced blocks of a Markdown file (``` or ~~~, indented ones too), in order."""
    blocks, lines = [], doc.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, fence = len(m["indent"]), m["fence"]
        lang = (m["info"].split() or [""])[0].lower()
        body, j = [], i + 1
        while j < len(lines):
            close = _FENCE.match(lines[j])
            if close and close["fence"][0] == fence[0] and len(close["fence"]) >= len(fence) \
                    and not close["info"]:
                break
            body.append(lines[j][indent:] if lines[j][:indent].strip() == "" else lines[j])
            j += 1
        blocks.append(Block(doc, i + 1, lang, "\n".join(body) + "\n"))
        i = j + 1
    return blocks


def runnable_blocks() -> list[Block]:
    return [b for doc in DOCUMENTS for b in fenced_blocks(doc) if b.lang in RUNNABLE]


# ------------------------------------------------------------------------------------------
# console blocks: commands and expected output
# ------------------------------------------------------------------------------------------


@dataclass
class Command:
    """A ``$ `` command of a console block (continuations joined) and its expected output."""

    text: str
    line: int  # 1-based line in the document
    expected: list[str] = field(default_factory=list)


def strip_comment(command: str) -> str:
    """The command without a trailing `` # comment`` (for matching against NOT_RUN)."""
    return re.sub(r"(^|\s)#(\s.*)?$", "", command).strip()


def parse_console(block: Block) -> list[Command]:
    """The commands of a console block; text before the first ``$ `` line is an error."""
    commands: list[Command] = []
    lines = block.text.splitlines()
    k = 0
    while k < len(lines):
        line, number = lines[k], block.line + 1 + k
        if line.startswith("$ "):
            text = line[2:]
            while text.endswith("\\") and k + 1 < len(lines):
                k += 1
                text = text[:-1] + " " + lines[k].strip()
            commands.append(Command(text.strip(), number))
        elif commands:
            commands[-1].expected.append(line)
        elif line.strip():
            raise AssertionError(f"{block.doc.name}:{number}: console block: output before the "
                                 f"first '$ ' command: {line!r} (prefix commands with '$ ')")
        k += 1
    for c in commands:
        while c.expected and not c.expected[-1].strip():
            c.expected.pop()
    return commands


_NUMBER = r"[-+]?(?:\d+(?:\.\d+)?|\.\d+)(?:[eE][-+]?\d+)?"
_NUMBER_RE = re.compile(rf"(?<![\w.]){_NUMBER}")


def _tolerance(doc_number: str) -> float | None:
    """Allowed absolute difference for a number as printed in the docs; None: must be equal."""
    mantissa, _, exponent = doc_number.lower().partition("e")
    if "." not in mantissa and not exponent:
        return None
    decimals = len(mantissa.partition(".")[2])
    unit = 10.0 ** (int(exponent or 0) - decimals)
    return max(unit, 1e-3 * abs(float(doc_number)))


def _line_pattern(expected: str) -> tuple[re.Pattern, list[str]]:
    """A regex for one expected line (numbers captured, ``...`` as any text) and its numbers."""
    parts, numbers = [], []
    for k, piece in enumerate(" ".join(expected.split()).split("...")):
        if k:
            parts.append(".*?")
        pos = 0
        for m in _NUMBER_RE.finditer(piece):
            parts.append(re.escape(piece[pos:m.start()]))
            parts.append(f"({_NUMBER})")
            numbers.append(m.group())
            pos = m.end()
        parts.append(re.escape(piece[pos:]))
    return re.compile("".join(parts)), numbers


def line_matches(expected: str, actual: str) -> bool:
    """One expected line against one printed line (rules in the module docstring)."""
    pattern, numbers = _line_pattern(expected)
    m = pattern.fullmatch(" ".join(actual.split()))
    if not m:
        return False
    for doc_number, printed in zip(numbers, m.groups(), strict=False):
        tol = _tolerance(doc_number)
        if tol is None:
            if int(doc_number) != int(float(printed)) or not re.fullmatch(r"[-+]?\d+", printed):
                return False
        elif abs(float(printed) - float(doc_number)) > tol:
            return False
    return True


def output_matches(expected: list[str], actual: list[str]) -> bool:
    """Expected lines (``...`` lines as wildcards) against all printed lines."""
    memo: dict[tuple[int, int], bool] = {}

    def match(i: int, j: int) -> bool:
        if (i, j) not in memo:
            if i == len(expected):
                memo[i, j] = j == len(actual)
            elif expected[i].strip() == "...":
                memo[i, j] = any(match(i + 1, k) for k in range(j, len(actual) + 1))
            else:
                memo[i, j] = j < len(actual) and line_matches(expected[i], actual[j]) \
                    and match(i + 1, j + 1)
        return memo[i, j]

    return match(0, 0)


# ------------------------------------------------------------------------------------------
# running
# ------------------------------------------------------------------------------------------


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTHONPATH", None)
    return env


def _run(argv: list[str], cwd: Path, what: str) -> subprocess.CompletedProcess:
    proc = subprocess.run(argv, cwd=cwd, env=_env(), capture_output=True, text=True,
                          timeout=TIMEOUT_S)
    if proc.returncode != 0:
        raise AssertionError(f"{what}: exit {proc.returncode}\n--- stdout\n{proc.stdout[-3000:]}"
                             f"\n--- stderr\n{proc.stderr[-3000:]}")
    return proc


def not_run_reason(command: str) -> str | None:
    bare = strip_comment(command)
    if bare in NOT_RUN:
        return NOT_RUN[bare][0]
    if bare.startswith(NOT_RUN_PREFIXES):
        return "installs packages into the venv the suite runs in"
    return None


def run_block(block: Block, cwd: Path, scripts: Path) -> list[str]:
    """Execute one block in ``cwd``; returns the commands it did not run (with the reason)."""
    skipped = []
    if block.lang == "python":
        script = scripts / f"{block.doc.stem}_{block.line}.py"
        script.write_text(block.text, encoding="utf-8")
        _run([sys.executable, str(script)], cwd, block.id)
    elif block.lang == "console":
        for c in parse_console(block):
            reason = not_run_reason(c.text)
            if reason:
                skipped.append(f"{strip_comment(c.text)}: {reason}")
                continue
            proc = _run(["bash", "-c", c.text], cwd, f"{block.doc.name}:{c.line}: $ {c.text}")
            if c.expected and not output_matches(c.expected, proc.stdout.rstrip("\n").split("\n")):
                raise AssertionError(
                    f"{block.doc.name}:{c.line}: $ {c.text}: printed output differs from the "
                    f"docs\n--- docs\n" + "\n".join(c.expected) + f"\n--- printed\n{proc.stdout}")
    else:
        lines = []
        for line in block.text.splitlines():
            command = line[2:] if line.startswith("$ ") else line
            reason = not_run_reason(command) if command.strip() else None
            if reason:
                skipped.append(f"{strip_comment(command)}: {reason}")
                command = ""
            lines.append(command)
        _run(["bash", "-c", "set -euo pipefail\n" + "\n".join(lines)], cwd, block.id)
    return skipped


class DocSession:
    """One document's working directory and how far its blocks have run."""

    def __init__(self, doc: Path, cwd: Path, scripts: Path):
        self.blocks = [b for b in fenced_blocks(doc) if b.lang in RUNNABLE]
        self.cwd, self.scripts, self.done = cwd, scripts, 0

    def run_through(self, block: Block) -> list[str]:
        """Run the blocks before ``block`` not yet run (as set-up), then ``block`` itself."""
        index = next(k for k, b in enumerate(self.blocks) if b.line == block.line)
        while self.done < index:  # earlier blocks were deselected: they set up this one
            earlier = self.blocks[self.done]
            self.done += 1
            run_block(earlier, self.cwd, self.scripts)
        self.done = index + 1
        return run_block(block, self.cwd, self.scripts)


@pytest.fixture(scope="session")
def doc_sessions(tmp_path_factory):
    sessions: dict[Path, DocSession] = {}

    def get(doc: Path) -> DocSession:
        if doc not in sessions:
            cwd = tmp_path_factory.mktemp(f"doc-{doc.stem}")
            sessions[doc] = DocSession(doc, cwd, tmp_path_factory.mktemp(f"scripts-{doc.stem}"))
        return sessions[doc]

    return get


BLOCKS = runnable_blocks()
#: documents whose blocks run in tests/test_docs_second.py: with ``--dist loadfile`` each test
#: file runs on one worker, and all the blocks in one file were the suite's serial tail (138 s)
SECOND = frozenset({"robustness.md", "sweeps.md", "controller.md", "vehicle.md", "mujoco.md",
                    "elastic.md", "gym.md"})
FIRST_BLOCKS = [b for b in BLOCKS if b.doc.name not in SECOND]
SECOND_BLOCKS = [b for b in BLOCKS if b.doc.name in SECOND]


@pytest.mark.parametrize("block", FIRST_BLOCKS, ids=[b.id for b in FIRST_BLOCKS])
def test_doc_block_runs(block: Block, doc_sessions):
    run_doc_block(block, doc_sessions)


def run_doc_block(block: Block, doc_sessions) -> None:
    """Run ``block`` after the blocks before it in its document; skip it if it runs nothing."""
    skipped = doc_sessions(block.doc).run_through(block)
    if skipped and len(skipped) == _command_count(block):
        pytest.skip("; ".join(skipped))


def test_the_two_halves_cover_every_block():
    assert {b.id for b in FIRST_BLOCKS} | {b.id for b in SECOND_BLOCKS} == {b.id for b in BLOCKS}
    assert not {b.id for b in FIRST_BLOCKS} & {b.id for b in SECOND_BLOCKS}
    assert SECOND <= {d.name for d in DOCUMENTS}


def _command_count(block: Block) -> int:
    if block.lang == "console":
        return len(parse_console(block))
    if block.lang == "python":
        return 1
    return sum(1 for line in block.text.splitlines()
               if line.strip() and not line.lstrip().startswith("#"))


def _run_commands() -> list[str]:
    """Every command line of every runnable shell/console block, comments stripped."""
    commands = []
    for b in BLOCKS:
        if b.lang == "console":
            commands += [strip_comment(c.text) for c in parse_console(b)]
        elif b.lang != "python":
            commands += [strip_comment(line.removeprefix("$ ")) for line in b.text.splitlines()]
    return [c for c in commands if c]


def test_not_run_list_is_used_and_covered():
    """What a NOT_RUN command stands for is run by another block (e.g. `make demo`)."""
    commands = _run_commands()
    assert any(c in NOT_RUN for c in commands), "NOT_RUN lists commands no doc shows"
    for command, (reason, covered_by) in NOT_RUN.items():
        if command in commands and covered_by is not None:
            assert any(c.startswith(covered_by) for c in commands if not not_run_reason(c)), \
                f"{command!r} is not run ({reason}); no block runs {covered_by!r} instead"


def test_every_runnable_block_is_collected():
    """Sanity of the collector: the guide has console and python blocks, ids are unique."""
    ids = [b.id for b in BLOCKS]
    assert len(ids) == len(set(ids))
    langs = {b.lang for b in BLOCKS if b.doc.name == "guide.md"}
    assert {"console", "python"} <= langs


@pytest.mark.parametrize("expected, printed, ok", [
    ("  |e_x|   1.690e-03", "  |e_x|                     1.690e-03", True),
    ("|e_qr| 9.398e-12", "|e_qr| 9.397e-12", True),           # one unit of the last digit
    ("|e_qr| 9.398e-12", "|e_qr| 9.380e-12", False),          # 0.19 %
    ("min tension (N) 2.298", "min tension (N) 2.303", False),
    ("200 of 200 samples: 90.0% converged", "200 of 200 samples: 90.0% converged", True),
    ("200 of 200 samples", "201 of 200 samples", False),       # integers are exact
    ("sample-000167.toml", "sample-000168.toml", False),
    ("took ... s, 1.0e+04 steps/s", "took 12.5 s, 1.0e+04 steps/s", True),
    ("wrote r.html (... MB)", "wrote r.gif (5.7 MB)", False),
])
def test_line_matching_rules(expected, printed, ok):
    assert line_matches(expected, printed) is ok


def test_wildcard_lines():
    assert output_matches(["a", "...", "d"], ["a", "b", "c", "d"])
    assert output_matches(["a", "...", "b"], ["a", "b"])
    assert not output_matches(["a", "d"], ["a", "b", "d"])
    assert not output_matches(["a"], ["a", "extra"])
