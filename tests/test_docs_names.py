"""Names in the docs that cannot go stale: every ``twinlift.`` dotted name and every ``tl.`` name
of README.md and docs/*.md resolves, every ``--flag`` written after ``twinlift COMMAND`` is an
option of that command's parser, every command line of a code block names a command, and every
``src/``, ``tests/`` or ``benchmarks/`` path (and ``test_file.py::test_name``) exists.

The executed blocks (tests/test_docs.py) check what they run; this file checks what the prose
and the unexecuted ``text`` blocks name. Nothing here compiles a kernel: resolving a name
imports its module only.
"""

from __future__ import annotations

import argparse
import importlib
import re
from functools import cache
from pathlib import Path

import pytest

from test_docs import DOCUMENTS, ROOT

#: a dotted name: ``twinlift.a.b`` (not inside a path such as ``src/twinlift/a.py``)
_DOTTED = re.compile(r"(?<![\w./-])(twinlift|tl)((?:\.[A-Za-z_]\w*)+)")
#: file name endings: ``twinlift.toml`` is a file, not a module
_FILE_ENDINGS = {"py", "md", "toml", "h5", "json", "csv", "png", "html", "gif", "txt"}
#: ``twinlift.x.NAME` = 4096``: a constant quoted with its value
_QUOTED_VALUE = re.compile(r"`(twinlift(?:\.\w+)+)` = (-?\d+(?:\.\d+)?)\b")
_FLAG = re.compile(r"(?<![\w-])--[a-z][\w-]*")
_PATH = re.compile(r"(?<![\w/.-])((?:src|tests|benchmarks)/[\w/.-]*\w)(?:::(\w+))?")
_TEST_REF = re.compile(r"(?<![\w/.-])(test_\w+\.py)::(\w+)")


def _lines():
    """``(document, 1-based line number, text)`` of every line of every document."""
    for doc in DOCUMENTS:
        for number, text in enumerate(doc.read_text(encoding="utf-8").splitlines(), 1):
            yield doc, number, text


def _where(doc: Path, number: int) -> str:
    return f"{doc.relative_to(ROOT)}:{number}"


# ------------------------------------------------------------------------------------------
# dotted names
# ------------------------------------------------------------------------------------------


@cache
def resolve(dotted: str):
    """The object a dotted name ``twinlift.a.b.c`` names; raises LookupError if none.

    The longest importable module prefix is imported, then the rest is read as attributes (an
    attribute that is not there may be a submodule not imported yet)."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        name = ".".join(parts[:k])
        try:
            obj = importlib.import_module(name)
            break
        except ModuleNotFoundError as exc:
            if exc.name is None or not (name == exc.name or name.startswith(exc.name + ".")):
                raise  # the module exists but one of its imports is missing: a real error
    else:
        raise LookupError(f"{dotted}: no module {parts[0]!r}")
    for part in parts[k:]:
        if hasattr(obj, part):
            obj = getattr(obj, part)
            continue
        try:
            obj = importlib.import_module(f"{obj.__name__}.{part}")
        except (ModuleNotFoundError, AttributeError, TypeError):
            raise LookupError(f"{dotted}: {'.'.join(parts[:parts.index(part)])} has no "
                              f"{part!r}") from None
    return obj


def dotted_names():
    """``(where, full dotted name)`` of every ``twinlift.``/``tl.`` name in the documents."""
    for doc, number, text in _lines():
        for m in _DOTTED.finditer(text):
            tail = m.group(2).split(".")[1:]
            if tail[-1] in _FILE_ENDINGS:
                continue
            yield _where(doc, number), "twinlift." + ".".join(tail)


def stale_names() -> list[str]:
    stale = []
    for where, name in dotted_names():
        try:
            resolve(name)
        except LookupError as exc:
            stale.append(f"{where}: {exc}")
    return stale


def test_every_dotted_name_resolves():
    names = list(dotted_names())
    assert len(names) > 100  # the collector finds them (README and docs name many)
    stale = stale_names()
    assert not stale, "names in the docs that do not exist:\n" + "\n".join(stale)


def test_quoted_constants_have_their_value():
    """``twinlift.engine.driver.CHUNK` = 4096``: the value the docs quote is the code's."""
    wrong, seen = [], 0
    for doc, number, text in _lines():
        for m in _QUOTED_VALUE.finditer(text):
            seen += 1
            try:
                value = resolve(m.group(1))
            except LookupError as exc:
                wrong.append(f"{_where(doc, number)}: {exc}")
                continue
            if float(value) != float(m.group(2)):
                wrong.append(f"{_where(doc, number)}: {m.group(1)} is {value!r}, the docs say "
                             f"{m.group(2)}")
    assert seen, "the docs quote no constant with its value any more: update this test"
    assert not wrong, "\n".join(wrong)


# ------------------------------------------------------------------------------------------
# command line
# ------------------------------------------------------------------------------------------


@cache
def command_options() -> dict[str, frozenset[str]]:
    """Every subcommand's option strings (its own sub-subcommands' too, e.g. ``scenario``)."""
    from twinlift.cli import COMMAND_TABLE, build_parser

    options = {}
    for command in COMMAND_TABLE:
        root = build_parser(command.name)
        sub = next(a for a in root._actions if isinstance(a, argparse._SubParsersAction))
        found: set[str] = set()

        def walk(parser, found=found):
            for action in parser._actions:
                found.update(action.option_strings)
                if isinstance(action, argparse._SubParsersAction):
                    for child in action.choices.values():
                        walk(child)

        walk(sub.choices[command.name])
        options[command.name] = frozenset(found)
    return options


def _logical_lines(lines: list[str]):
    """``(index, text)`` with continuations joined: a trailing ``\\``, or a next line that
    starts with white space and ``[`` (the synopsis style of README.md)."""
    k = 0
    while k < len(lines):
        start, text = k, lines[k]
        while k + 1 < len(lines) and (text.rstrip().endswith("\\")
                                      or re.match(r"\s+\[", lines[k + 1])):
            k += 1
            text = text.rstrip().removesuffix("\\") + " " + lines[k].strip()
        yield start, text
        k += 1


def command_flags():
    """``(where, command, flag)`` for every ``--flag`` after ``twinlift COMMAND`` on a line
    (up to the closing backtick, a `` # `` comment or the next ``twinlift``)."""
    commands = "|".join(map(re.escape, command_options()))
    pattern = re.compile(rf"\btwinlift ({commands})(?![\w-])")
    for doc in DOCUMENTS:
        lines = doc.read_text(encoding="utf-8").splitlines()
        for k, text in _logical_lines(lines):
            for m in pattern.finditer(text):
                segment = re.split(r"`|\btwinlift |(?<!\S)#\s", text[m.end():])[0]
                for flag in _FLAG.findall(segment):
                    yield _where(doc, k + 1), m.group(1), flag


def unknown_flags() -> list[str]:
    options = command_options()
    return [f"{where}: twinlift {command} has no option {flag}"
            for where, command, flag in command_flags() if flag not in options[command]]


def test_every_flag_of_a_command_exists():
    assert sum(1 for _ in command_flags()) > 50
    unknown = unknown_flags()
    assert not unknown, "\n".join(unknown)


def test_every_command_line_of_a_block_names_a_command():
    """A code-block line that runs ``twinlift WORD`` names a subcommand (or --help/--version)."""
    from test_docs import fenced_blocks

    known = set(command_options()) | {"--help", "--version", "-h"}
    wrong, seen = [], 0
    for doc in DOCUMENTS:
        for block in fenced_blocks(doc):
            for offset, line in enumerate(block.text.splitlines(), 1):
                m = re.match(r"\s*(?:\$ )?(?:\S+=\S+ )*(?:\.venv/bin/)?twinlift (\S+)", line)
                if m:
                    seen += 1
                    if m.group(1) not in known:
                        wrong.append(f"{_where(doc, block.line + offset)}: {line.strip()}")
    assert seen > 20
    assert not wrong, "unknown twinlift commands:\n" + "\n".join(wrong)


# ------------------------------------------------------------------------------------------
# files and tests named
# ------------------------------------------------------------------------------------------


def missing_paths() -> list[str]:
    missing = []
    for doc, number, text in _lines():
        for m in _PATH.finditer(text):
            if any(part.isupper() for part in m.group(1).split("/")):
                continue  # a placeholder: `pytest tests/FILE -k NAME`
            path = ROOT / m.group(1)
            if not path.exists():
                missing.append(f"{_where(doc, number)}: {m.group(1)} does not exist")
            elif m.group(2) and not re.search(rf"^\s*(?:async )?def {m.group(2)}\b",
                                              path.read_text(encoding="utf-8"), re.M):
                missing.append(f"{_where(doc, number)}: {m.group(1)} has no {m.group(2)}")
        for m in _TEST_REF.finditer(text):
            path = ROOT / "tests" / m.group(1)
            if not path.exists():
                missing.append(f"{_where(doc, number)}: tests/{m.group(1)} does not exist")
            elif not re.search(rf"^\s*def {m.group(2)}\b", path.read_text(encoding="utf-8"),
                               re.M):
                missing.append(f"{_where(doc, number)}: tests/{m.group(1)} has no "
                               f"{m.group(2)}")
    return missing


def test_every_named_file_and_test_exists():
    missing = missing_paths()
    assert not missing, "\n".join(missing)


# ------------------------------------------------------------------------------------------
# the checks catch what they are for
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["twinlift.full_loop", "twinlift.simulate.CHUNK",
                                  "twinlift.batch.no_such_function", "twinlift.engine.nothing"])
def test_a_stale_name_is_caught(name):
    with pytest.raises(LookupError):
        resolve(name)


@pytest.mark.parametrize("name", ["twinlift.engine.loop", "twinlift.engine.driver.CHUNK",
                                  "twinlift.Scenario.preset", "twinlift.batch.simulate_batch",
                                  "twinlift.analysis.compare.study_scenarios"])
def test_a_live_name_resolves(name):
    resolve(name)


def test_a_stale_flag_and_a_continued_line_are_caught(tmp_path, monkeypatch):
    import test_docs_names as this

    doc = tmp_path / "stale.md"
    doc.write_text("Run `twinlift run --preset paper --no-such-flag`.\n\n```text\n"
                   "twinlift sweep my.toml [--samples N]\n"
                   "               [--gone-flag]   # comment --not-a-flag\n```\n"
                   "`twinlift compare` with `--controllers` is fine (not after the command).\n",
                   encoding="utf-8")
    monkeypatch.setattr(this, "DOCUMENTS", [doc])
    monkeypatch.setattr(this, "ROOT", tmp_path)
    assert sorted(this.unknown_flags()) == [
        "stale.md:1: twinlift run has no option --no-such-flag",
        "stale.md:4: twinlift sweep has no option --gone-flag"]
