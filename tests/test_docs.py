"""The docs cannot drift: every output block of README.md and docs/*.md is re-run and compared.

Output blocks
    A fenced code block whose lines start with `$ ` (shell) or `>>> ` (Python) is an output
    block; any other fenced block (JSON snippets, commands for a live robot) is not run.

    Shell: a line `$ COMMAND` (continued on the next line while it ends with a backslash) is
    run with `bash -o pipefail -c`; the lines up to the next `$ ` line are its expected stdout.
    `make demo` is run as `handeye demo` (the rest of the target is the environment set-up).
    stderr is not compared (it is shown when a command fails) unless the block says
    `stderr=merge`. Every command must exit 0 unless the block says `exit=N`.

    Python: `>>> ` starts a statement, `... ` continues it (with the space: a bare `...` line
    is an elision), the lines up to the next `>>> ` are what it prints (expression values are
    echoed as in the interactive interpreter). An exception prints `Traceback (most recent call
    last):` and `module.Error: message` (write `...` between them for the stack, as the REPL
    would show it), so an unexpected one is a mismatch. All Python blocks of a document share
    one interpreter.

    Numbers in prose are not checked: cite a block's output, or benchmarks/RESULTS.md.

Session
    Each document runs in order in its own temporary folder T: commands run in T/work, so a
    block can use what an earlier block of the same document wrote; `../shared/data` is the
    shared data sets ($HANDEYE_SHARED_DATA, else `../shared/data` beside the checkout or
    beside the main git worktree; a document that needs them is skipped when they are
    missing). `handeye`, `python` and `python3` run this interpreter with this checkout's
    `src/`; COLUMNS=100 and OPENBLAS/OMP/MKL_NUM_THREADS=1 (unless set) for every command.
    T's absolute path prints as `/path/to`. `handeye` goes through one command server per
    document that imported the CLI once and forks a child per command, which takes over the
    command's stdin/stdout/stderr, directory, environment and arguments (pipes and redirections
    work as usual); HANDEYE_DOCS_FORK=0 runs a fresh `python -m handeye` per command instead.

Comparison
    Trailing spaces and trailing blank lines are ignored. A line matches when it is equal, or
    when its text around the numbers is equal (runs of whitespace count as one space, since
    column padding moves with a number's width) and every number is within the tolerance.
    Default: numbers with a decimal point or exponent may differ by 1 unit in their last
    printed digit, integers must be equal. A line `...` matches any run of lines (also none),
    so a block may show part of a long output.

Directive
    An HTML comment as the last non-blank line before the fence sets how a block runs:

        <!-- docs-test: tolerance=rel:0.02 ignore=^time: -->

    - `tolerance=SPEC[,SPEC]`: a number also matches within any of `rel:X` (relative),
      `abs:X` (absolute) or `last:N` (N units of the last printed digit); rel/abs apply to
      integers too.
    - `ignore=REGEX` (repeatable; shell-quoted when it has spaces): lines matching it are
      dropped from both sides (wall times).
    - `exit=N`: every command of the block must exit with N.
    - `stderr=merge`: stderr is part of the compared output (in order).
    - `skip=REASON`: do not run the block.
    - `timeout=SECONDS`: per command (default 600).

Regenerate with `python scripts/update_docs.py [FILE...]`: outputs that still match are left as
written, the others are replaced by what the command printed, keeping each `...` elision with as
many lines before, between and after as the author showed; `--check` reports without writing.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from helpers import docs_blocks as docs
from helpers.docs_blocks import (
    Options,
    compare,
    lines_match,
    numbers_match,
    parse_blocks,
    regenerate,
)

REPO = docs.REPO
README_MAX_BYTES = 10_000


def _documents() -> list[object]:
    params: list[object] = []
    for path in docs.document_paths():
        blocks = parse_blocks(path.read_text(encoding="utf-8"), docs.display_name(path))
        marks = [pytest.mark.slow] if blocks else []
        params.append(pytest.param(path, marks=marks, id=docs.display_name(path)))
    return params


@pytest.mark.parametrize("path", _documents())
def test_docs_outputs_match_their_commands(path: Path) -> None:
    run = docs.run_document(path)
    if run.skipped:
        pytest.skip(run.skipped)
    reports = list(docs.iter_failures(run))
    assert not reports, "\n\n".join(reports)


# ---- the harness itself (fast) --------------------------------------------------------------


def test_numbers_match_last_digit_by_default() -> None:
    assert numbers_match("0.270", "0.271", ())
    assert not numbers_match("0.270", "0.272", ())
    assert numbers_match("1.2e-05", "1.3e-05", ())
    assert not numbers_match("88", "87", ())  # integers are exact
    assert numbers_match("88", "87", (("abs", 1.0),))
    assert numbers_match("-7.103145315926916", "-7.103145", (("rel", 1e-6),))
    assert numbers_match("-0.000", "0.000", ())


def test_lines_match_text_exactly_and_numbers_within_tolerance() -> None:
    assert lines_match("TSAI     0.0303   0.258", "TSAI     0.0303    0.259", ())
    assert lines_match("x 9.99 mm", "x 10.00 mm", ())  # padding moves with the width
    assert not lines_match("x 9.99 mm", "x 9.99 deg", ())
    assert not lines_match("chessboard 9x6", "chessboard 9x7", ())  # 9x6 is text
    assert not lines_match("a 1.0 b", "a 1.0 b 2.0", ())
    assert lines_match("version 1.2.3", "version 1.2.3", ())
    assert not lines_match("version 1.2.3", "version 1.2.4", ())


def test_compare_elision_and_ignore() -> None:
    out = ["head", "a 1", "b 2", "c 3", "time: 2.0 s", "tail"]
    assert compare(["head", "...", "tail"], out) is None
    assert compare(["head", "...", "c 3", "...", "tail"], out) is None
    assert compare(["...", "tail"], out) is None
    assert compare(["head", "a 1", "b 2", "c 3", "time: 9.9 s", "tail"], out) is not None
    assert (
        compare(
            ["head", "a 1", "b 2", "c 3", "time: 9.9 s", "tail"], out, Options(ignore=("^time:",))
        )
        is None
    )
    missing = compare(["head", "...", "d 4", "...", "tail"], out)
    assert missing is not None
    assert missing.expected_index == 2
    timed = compare(["head", "a 1", "b 9", "...", "tail"], out, Options(ignore=("^time:",)))
    assert timed is not None
    assert (timed.expected_index, timed.actual_index) == (2, 2)
    longer = compare(["head"], out)
    assert longer is not None
    assert longer.note == "output has more lines"
    short = compare([*out, "more"], out)
    assert short is not None
    assert short.note == "output ended"


def test_regenerate_keeps_the_authors_elisions() -> None:
    new = [f"line {k}" for k in range(10)]
    assert regenerate(["old 0", "old 1", "...", "old 9"], new) == [
        "line 0",
        "line 1",
        "...",
        "line 9",
    ]
    middle = ["a", "...", "line 5 shaped", "...", "z"]
    assert regenerate(middle, ["a", "b", "c", "line 5 shaped", "d", "z"]) == middle
    assert regenerate(["a", "...", "z"], ["only"]) == ["only"]
    assert regenerate(["Traceback", "...", "Error: old"], ["Traceback", "Error: new"]) == [
        "Traceback",
        "...",
        "Error: new",
    ]
    assert regenerate(["a"], ["x", "y"]) == ["x", "y"]


def test_parse_blocks_reads_commands_outputs_and_directives() -> None:
    text = "\n".join(
        [
            "text",
            "<!-- docs-test: tolerance=rel:0.01 ignore='^time: ' exit=1 -->",
            "```",
            "$ handeye solve a \\",
            "    --json",
            "out 1",
            "",
            "$ echo b",
            "b",
            "```",
            "```json",
            '{"not": "run"}',
            "```",
            "```python",
            ">>> for k in range(2):",
            "...     print(k)",
            "0",
            "...",
            ">>> 1 + 1",
            "2",
            "```",
        ]
    )
    shell, python = parse_blocks(text)
    assert shell.kind == "shell"
    assert shell.line == 3
    assert shell.options == Options(tolerances=(("rel", 0.01),), ignore=("^time: ",), exit=1)
    first, second = shell.commands
    assert first.source == "handeye solve a \\\n    --json"
    assert (first.line, first.output_line, first.expected) == (4, 6, ("out 1",))
    assert second.expected == ("b",)
    assert python.kind == "python"
    assert [c.source for c in python.commands] == ["for k in range(2):\n    print(k)", "1 + 1"]
    assert python.commands[0].expected == ("0", "...")


def test_parse_blocks_rejects_bad_directives() -> None:
    with pytest.raises(docs.DocsError, match="unknown option"):
        parse_blocks("<!-- docs-test: colour=red -->\n```\n$ true\n```\n")
    with pytest.raises(docs.DocsError, match="without"):
        parse_blocks("<!-- docs-test: exit=1 -->\n```\nplain\n```\n")
    with pytest.raises(docs.DocsError, match="before any output"):
        parse_blocks("```\noutput first\n$ true\n```\n")


def test_updated_text_rewrites_only_what_drifted(tmp_path: Path) -> None:
    doc = tmp_path / "doc.md"
    doc.write_text(
        "intro\n\n```\n$ printf 'a 1.00\\nb\\nc\\n'\na 1.01\n...\nc\n\n$ echo same\nsame\n```\n"
        "\n<!-- docs-test: ignore=^t -->\n```\n$ printf 't 5\\nkeep\\n'\nt 4\nkeep\n```\n",
        encoding="utf-8",
    )
    run = docs.run_document(doc)
    assert [o.ok for o in run.outcomes] == [True, True, True]
    doc.write_text(run.text.replace("a 1.01", "a 1.05"), encoding="utf-8")
    run = docs.run_document(doc)
    assert [o.ok for o in run.outcomes] == [False, True, True]
    assert "doc.md:4: (block at line 3) `printf" in docs.describe(run.failures[0], doc)
    new = docs.updated_text(run)
    assert new == run.text.replace("a 1.05", "a 1.00")


def test_python_blocks_share_one_interpreter_and_show_exceptions(tmp_path: Path) -> None:
    doc = tmp_path / "doc.md"
    doc.write_text(
        "```python\n>>> x = 2\n>>> x * 3\n6\n```\n\n```python\n>>> print(x)\n2\n"
        ">>> int('a')\nTraceback (most recent call last):\n...\n"
        "ValueError: invalid literal for int() with base 10: 'a'\n```\n",
        encoding="utf-8",
    )
    run = docs.run_document(doc)
    assert [o.ok for o in run.outcomes] == [True, True, True, True]


def _session_results(fork: str, monkeypatch: pytest.MonkeyPatch) -> list[tuple[int, str, str]]:
    monkeypatch.setenv(docs.FORK_ENV, fork)
    plain, merged = Options(), Options(stderr=True)
    with docs.session() as state:
        return [
            state.run_shell("handeye --version", plain),
            state.run_shell("handeye demo --help | head -n 2 && echo piped", plain),
            state.run_shell("handeye solve missing/; echo after", merged),
            state.run_shell("handeye solve", plain),
        ]


@pytest.mark.slow
def test_session_command_server_behaves_like_a_fresh_process(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    forked = _session_results("1", monkeypatch)
    fresh = _session_results("0", monkeypatch)
    assert forked == fresh
    assert [status for status, _, _ in forked] == [0, 0, 0, 2]
    assert forked[2][1].startswith("handeye: error: data set: no dataset.json")
    assert forked[2][1].endswith("after\n")


# ---- structure ------------------------------------------------------------------------------


FENCE = re.compile(r"^(?P<fence>`{3,}|~{3,})")


def _anchors(text: str) -> set[str]:
    """GitHub's heading anchors of a Markdown text (fenced blocks skipped)."""
    out: set[str] = set()
    seen: dict[str, int] = {}
    fence: str | None = None
    for line in text.split("\n"):
        match = FENCE.match(line)
        if match:
            marker = match["fence"][0] * 3
            if fence is None:
                fence = marker
            elif line.startswith(fence):
                fence = None
            continue
        if fence is not None or not line.startswith("#"):
            continue
        title = line.lstrip("#").strip().lower()
        slug = re.sub(r"[^\w\- ]", "", title).replace(" ", "-")
        count = seen.get(slug, 0)
        seen[slug] = count + 1
        out.add(slug if count == 0 else f"{slug}-{count}")
    return out


def _markdown_links(text: str) -> list[str]:
    """Relative link targets `[..](target)` of a Markdown text (no URLs)."""
    targets = re.findall(r"\]\(([^)\s]+)\)", text)
    return [t for t in targets if not re.match(r"^[a-z]+:", t)]


def test_readme_is_short_and_shows_the_two_commands() -> None:
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert len(readme.encode("utf-8")) <= README_MAX_BYTES
    assert "make demo" in readme
    assert "make test" in readme


def test_readme_links_every_document() -> None:
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    linked = {link.partition("#")[0] for link in _markdown_links(readme)}
    for path in sorted((REPO / "docs").glob("*.md")):
        assert f"docs/{path.name}" in linked, f"README does not link docs/{path.name}"


def _link_problems(source: Path, link: str) -> list[str]:
    target, _, anchor = link.partition("#")
    path = (source.parent / target).resolve() if target else source
    if not path.exists():
        return [f"{docs.display_name(source)}: link {link}: no file {path}"]
    if anchor and path.suffix == ".md" and anchor not in _anchors(path.read_text(encoding="utf-8")):
        return [f"{docs.display_name(source)}: link {link}: no heading #{anchor}"]
    return []


def test_links_in_the_docs_and_meta_json_resolve() -> None:
    problems = []
    for path in docs.document_paths():
        for link in _markdown_links(path.read_text(encoding="utf-8")):
            problems += _link_problems(path, link)
    meta = json.loads((REPO / "meta.json").read_text(encoding="utf-8"))
    links = [meta["markdown_link"], *(m["markdown_link"] for m in meta["models"])]
    for link in links:
        problems += _link_problems(REPO / "meta.json", link)
    assert not problems, "\n".join(problems)
