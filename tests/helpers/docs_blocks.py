"""Run the output blocks of the Markdown docs and compare them with what the commands print.

Used by `tests/test_docs.py` (the check) and `scripts/update_docs.py` (the regeneration); the
block syntax is documented at the top of `tests/test_docs.py`.
"""

from __future__ import annotations

import difflib
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import IO

REPO = Path(__file__).resolve().parents[2]
DOC_FILES = ("README.md", "docs/*.md")
"""The documents checked by default (globs relative to the repository root)."""

COLUMNS = "100"
"""Terminal width every command sees (argparse wraps `--help` by it)."""

PLACEHOLDER = "/path/to"
"""What the session's temporary folder prints as (`/path/to/work`, `/path/to/shared/data`)."""

ELISION = "..."
"""An expected-output line that matches any run of lines (also none)."""

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Set to 1 unless given: BLAS threads spinning beside handeye's own workers triple the CPU
time of `evaluate` on two busy cores, and one thread keeps the rounding the same everywhere."""

SOCKET_PATH_MAX = 100
"""Longer Unix socket paths do not bind everywhere (then commands run as fresh processes)."""

DEFAULT_TIMEOUT_S = 600.0
"""Longest a single command may run."""

_DIRECTIVE = re.compile(r"^<!--\s*docs-test:(?P<body>.*?)-->\s*$")
_FENCE = re.compile(r"^(?P<fence>`{3,}|~{3,})(?P<info>.*)$")
_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?!\w|\.\d)")
_SPACE = re.compile(r"\s+")
_SHELL_PROMPT = "$ "
_PY_PROMPT = ">>> "
_PY_MORE = "... "

# One persistent interpreter per document runs its Python blocks (a shared namespace, like a
# REPL): it reads a JSON list of statements per line and answers a JSON list of their stdout.
_PY_SESSION = r"""
import contextlib, io, json, sys
channel = sys.stdout
sys.stdout = sys.stderr
namespace = {"__name__": "__main__"}
for line in sys.stdin:
    outputs = []
    for source in json.loads(line):
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer):
            try:
                exec(compile(source + "\n", "<docs>", "single"), namespace)
            except Exception as err:
                kind = type(err)
                name = kind.__qualname__
                if kind.__module__ not in ("builtins", "__main__"):
                    name = kind.__module__ + "." + name
                print("Traceback (most recent call last):")
                print(f"{name}: {err}" if str(err) else name)
        outputs.append(buffer.getvalue())
    channel.write(json.dumps(outputs) + "\n")
    channel.flush()
"""


FORK_ENV = "HANDEYE_DOCS_FORK"
"""Set to 0 to run every `handeye` command as a fresh `python -m handeye` process."""

# `handeye` in a session is a small client of one server per document that has imported the
# CLI once and forks a child per command: the child takes the client's stdin/stdout/stderr (file
# descriptors passed over a Unix socket), working directory, environment and arguments and runs
# `handeye.cli.main.main(argv)`, so pipes and redirections behave as with a fresh process, minus
# a second of imports per command.
_FORK_SERVER = r"""
import json, os, select, socket, sys, traceback
path = sys.argv[1]
try:
    from handeye.cli import main as cli
    getattr(cli, "build_parser", lambda: None)()  # imports every subcommand module
except BaseException:
    traceback.print_exc()
    open(path + ".failed", "w").close()
    raise SystemExit(1)
listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
listener.bind(path + ".new")
listener.listen(16)
os.rename(path + ".new", path)
children = {}
parent = os.getppid()

def run(request):
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    if os.environ.get("PYTHONUNBUFFERED"):
        sys.stdout = open(1, "w", encoding="utf-8", closefd=False, buffering=1)
        sys.stdout.reconfigure(write_through=True)
    sys.argv = ["handeye", *request["argv"]]
    try:
        code = cli.main(request["argv"])
    except SystemExit as stop:
        code = stop.code
        if code is None:
            code = 0
        elif not isinstance(code, int):
            print(code, file=sys.stderr)
            code = 1
    except BaseException:
        traceback.print_exc()
        code = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:
            pass
    return int(code) & 0xFF

def serve(conn):
    header, fds, _, _ = socket.recv_fds(conn, 8, 3)
    size = int.from_bytes(header, "big")
    data = b""
    while len(data) < size:
        chunk = conn.recv(size - len(data))
        if not chunk:
            raise EOFError("client went away")
        data += chunk
    request = json.loads(data)
    pid = os.fork()
    if pid == 0:
        listener.close()
        conn.close()
        for target, fd in enumerate(fds):
            os.dup2(fd, target)
            os.close(fd)
        os._exit(run(request))
    for fd in fds:
        os.close(fd)
    children[pid] = conn

while True:
    ready, _, _ = select.select([listener], [], [], 0.02 if children else 1.0)
    if os.getppid() != parent:
        break  # the harness is gone
    if ready:
        conn, _ = listener.accept()
        try:
            serve(conn)
        except Exception:
            traceback.print_exc()
            conn.close()
    while children:
        pid, status = os.waitpid(-1, os.WNOHANG)
        if pid == 0:
            break
        conn = children.pop(pid, None)
        if conn is not None:
            code = os.waitstatus_to_exitcode(status)
            try:
                conn.sendall((code if code >= 0 else 128 - code).to_bytes(4, "big"))
            except OSError:
                pass
            conn.close()
"""

_FORK_CLIENT = r"""
import json, os, socket, sys, time
path, argv = sys.argv[1], sys.argv[2:]
sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
deadline = time.monotonic() + 300.0
while True:
    try:
        sock.connect(path)
        break
    except (FileNotFoundError, ConnectionRefusedError):
        if os.path.exists(path + ".failed") or time.monotonic() > deadline:
            os.execv(sys.executable, [sys.executable, "-m", "handeye", *argv])  # no server
        time.sleep(0.02)
data = json.dumps({"argv": argv, "cwd": os.getcwd(), "env": dict(os.environ)}).encode()
socket.send_fds(sock, [len(data).to_bytes(8, "big")], [0, 1, 2])
sock.sendall(data)
reply = b""
while len(reply) < 4:
    chunk = sock.recv(4 - len(reply))
    if not chunk:
        sys.exit("handeye (docs session): the command server went away")
    reply += chunk
sys.exit(int.from_bytes(reply, "big"))
"""


class DocsError(Exception):
    """A document's block or directive cannot be parsed."""


# ---- parsing ------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class Options:
    """How a block is run and compared (the `<!-- docs-test: ... -->` directive)."""

    tolerances: tuple[tuple[str, float], ...] = ()
    ignore: tuple[str, ...] = ()
    exit: int = 0
    stderr: bool = False
    skip: str | None = None
    timeout_s: float = DEFAULT_TIMEOUT_S


@dataclass(frozen=True, slots=True, kw_only=True)
class Command:
    """One command (`$ ...`) or Python statement (`>>> ...`) and its expected output.

    Attributes:
        source: The command line (continuation lines joined) or the statement's source.
        line: File line (1-based) of its prompt.
        output_line: File line of its first expected output line.
        expected: Expected output lines, as written (`...` elisions included).
    """

    source: str
    line: int
    output_line: int
    expected: tuple[str, ...]


@dataclass(frozen=True, slots=True, kw_only=True)
class Block:
    """A fenced code block with commands.

    Attributes:
        kind: `shell` (`$ ` prompts) or `python` (`>>> ` prompts).
        line: File line of the opening fence.
        body: Index range of the lines between the fences (0-based, end exclusive).
        options: The directive's options.
        commands: The commands, in order.
    """

    kind: str
    line: int
    body: tuple[int, int]
    options: Options
    commands: tuple[Command, ...]


def _parse_options(text: str, where: str) -> Options:
    options = Options()
    try:
        words = shlex.split(text)
    except ValueError as err:
        msg = f"{where}: docs-test directive: {err}"
        raise DocsError(msg) from None
    for word in words:
        key, _, value = word.partition("=")
        if key == "tolerance":
            specs = []
            for spec in value.split(","):
                kind, _, number = spec.partition(":")
                if kind not in ("rel", "abs", "last") or not number:
                    msg = f"{where}: tolerance: expected rel:X, abs:X or last:N, got {spec!r}"
                    raise DocsError(msg)
                specs.append((kind, float(number)))
            options = replace(options, tolerances=(*options.tolerances, *specs))
        elif key == "ignore":
            re.compile(value)
            options = replace(options, ignore=(*options.ignore, value))
        elif key == "exit":
            options = replace(options, exit=int(value))
        elif key == "stderr" and value == "merge":
            options = replace(options, stderr=True)
        elif key == "skip":
            options = replace(options, skip=value or "skipped")
        elif key == "timeout":
            options = replace(options, timeout_s=float(value))
        else:
            msg = (
                f"{where}: docs-test: unknown option {word!r} (expected tolerance=, ignore=, "
                "exit=, stderr=merge, skip=, timeout=)"
            )
            raise DocsError(msg)
    return options


def _with_output(
    lines: Sequence[str], first: int, start: int, k: int, source: list[str], prompt: str
) -> tuple[Command, int]:
    """The command whose source ends before line `k`, with its output up to the next prompt."""
    out_start = k
    while k < len(lines) and not lines[k].startswith(prompt):
        k += 1
    command = Command(
        source="\n".join(source),
        line=first + start,
        output_line=first + out_start,
        expected=_trim(lines[out_start:k]),
    )
    return command, k


def _shell_commands(lines: Sequence[str], first: int, where: str) -> tuple[Command, ...]:
    commands: list[Command] = []
    k = 0
    while k < len(lines):
        line = lines[k]
        if not line.startswith(_SHELL_PROMPT):
            msg = f"{where}:{first + k}: expected a `$ ` command before any output, got {line!r}"
            raise DocsError(msg)
        start = k
        source = [line[len(_SHELL_PROMPT) :]]
        while source[-1].endswith("\\") and k + 1 < len(lines):
            k += 1
            source.append(lines[k])
        k += 1
        command, k = _with_output(lines, first, start, k, source, _SHELL_PROMPT)
        commands.append(command)
    return tuple(commands)


def _python_commands(lines: Sequence[str], first: int, where: str) -> tuple[Command, ...]:
    commands: list[Command] = []
    k = 0
    while k < len(lines):
        line = lines[k]
        if not (line.startswith(_PY_PROMPT) or line == _PY_PROMPT.strip()):
            msg = (
                f"{where}:{first + k}: expected a `>>> ` statement before any output, got {line!r}"
            )
            raise DocsError(msg)
        start = k
        source = [line[len(_PY_PROMPT) :]]
        k += 1
        while k < len(lines) and lines[k].startswith(_PY_MORE):
            source.append(lines[k][len(_PY_MORE) :])
            k += 1
        command, k = _with_output(lines, first, start, k, source, _PY_PROMPT)
        commands.append(command)
    return tuple(commands)


def _trim(lines: Sequence[str]) -> tuple[str, ...]:
    """Strip trailing spaces of every line and drop trailing blank lines."""
    out = [line.rstrip() for line in lines]
    while out and not out[-1]:
        out.pop()
    return tuple(out)


def parse_blocks(text: str, where: str = "<text>") -> tuple[Block, ...]:
    """Return the blocks with commands of a Markdown text (fences at the start of a line).

    Raises:
        DocsError: On a malformed directive, a directive before a block without commands, or
            output before the first command.
    """
    lines = text.split("\n")
    blocks: list[Block] = []
    k = 0
    while k < len(lines):
        match = _FENCE.match(lines[k])
        if not match:
            k += 1
            continue
        fence = match["fence"]
        end = k + 1
        while end < len(lines) and not (
            lines[end].startswith(fence) and not lines[end].strip(fence[0]).strip()
        ):
            end += 1
        body = lines[k + 1 : end]
        previous = k - 1
        while previous >= 0 and not lines[previous].strip():
            previous -= 1
        directive = _DIRECTIVE.match(lines[previous]) if previous >= 0 else None
        options = (
            _parse_options(directive["body"], f"{where}:{previous + 1}") if directive else Options()
        )
        if any(line.startswith(_SHELL_PROMPT) for line in body):
            kind, commands = "shell", _shell_commands(body, k + 2, where)
        elif any(line.startswith(_PY_PROMPT) for line in body):
            kind, commands = "python", _python_commands(body, k + 2, where)
        elif directive:
            msg = (
                f"{where}:{k + 1}: docs-test directive before a block without `$ ` or `>>> ` lines"
            )
            raise DocsError(msg)
        else:
            k = end + 1
            continue
        blocks.append(
            Block(kind=kind, line=k + 1, body=(k + 1, end), options=options, commands=commands)
        )
        k = end + 1
    return tuple(blocks)


# ---- comparison ---------------------------------------------------------------------------------


def _is_integer(token: str) -> bool:
    return "." not in token and "e" not in token.lower()


def _last_digit(token: str) -> float:
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return float(10.0 ** (int(exponent or 0) - decimals))


def numbers_match(expected: str, actual: str, tolerances: Sequence[tuple[str, float]]) -> bool:
    """Whether two printed numbers agree: `last:N` (always `last:1`), `rel:X`, `abs:X`."""
    e, a = float(expected), float(actual)
    if e == a:
        return True
    diff = abs(e - a)
    for kind, value in (("last", 1.0), *tolerances):
        if kind == "last":
            if _is_integer(expected) and _is_integer(actual):
                continue  # counts are exact unless rel: or abs: is given
            bound = value * max(_last_digit(expected), _last_digit(actual)) * (1.0 + 1e-9)
        else:
            bound = value * max(abs(e), abs(a)) if kind == "rel" else value
        if diff <= bound:
            return True
    return False


def _split(line: str) -> tuple[list[str], list[str]]:
    texts = [_SPACE.sub(" ", part) for part in _NUMBER.split(line.strip())]
    return texts, _NUMBER.findall(line.strip())


def lines_match(expected: str, actual: str, tolerances: Sequence[tuple[str, float]]) -> bool:
    """Whether an actual line matches an expected one.

    Equal after stripping trailing spaces; or the same text around the numbers (runs of
    whitespace compare as one space: column padding moves with a number's width) with every
    number within the tolerances.
    """
    if expected.rstrip() == actual.rstrip():
        return True
    e_text, e_numbers = _split(expected)
    a_text, a_numbers = _split(actual)
    if e_text != a_text or len(e_numbers) != len(a_numbers):
        return False
    return all(numbers_match(e, a, tolerances) for e, a in zip(e_numbers, a_numbers, strict=True))


def _segments(expected: Sequence[str]) -> list[list[int]]:
    """Indices of the explicit lines between elisions (a segment may be empty)."""
    segments: list[list[int]] = [[]]
    for index, line in enumerate(expected):
        if line == ELISION:
            segments.append([])
        else:
            segments[-1].append(index)
    return segments


@dataclass(frozen=True, slots=True, kw_only=True)
class Difference:
    """Where an output first departs from its expectation.

    Attributes:
        expected_index: Index into the expected lines (None: the actual output is longer).
        actual_index: Index into the actual lines (None: the actual output ended).
        note: What went wrong, in words.
    """

    expected_index: int | None
    actual_index: int | None
    note: str


def compare(
    expected: Sequence[str], actual: Sequence[str], options: Options | None = None
) -> Difference | None:
    """Compare expected lines (with `...` elisions) with actual lines; None when they match.

    Lines matching an `ignore` regex are dropped from both sides first. Each elision matches
    any run of lines; the explicit lines between elisions match the earliest place they fit.
    """
    options = options or Options()
    pattern = [re.compile(r) for r in options.ignore]
    kept = [i for i, line in enumerate(expected) if not any(p.search(line) for p in pattern)]
    want = [expected[i] for i in kept]
    got_at = [i for i, line in enumerate(actual) if not any(p.search(line) for p in pattern)]
    got = [actual[i] for i in got_at]
    tol = options.tolerances

    def mismatch(seg: Sequence[int], at: int) -> Difference | None:
        """The first line of `seg` that does not match when `seg` starts at got[at]."""
        for offset, index in enumerate(seg):
            if at + offset >= len(got):
                return Difference(
                    expected_index=kept[index], actual_index=None, note="output ended"
                )
            if not lines_match(want[index], got[at + offset], tol):
                return Difference(
                    expected_index=kept[index],
                    actual_index=got_at[at + offset],
                    note="line differs",
                )
        return None

    segments = _segments(want)
    head, tail = segments[0], segments[-1]
    found = mismatch(head, 0)
    if found is not None or len(segments) == 1:
        if found is None and len(got) > len(head):
            return Difference(
                expected_index=None, actual_index=got_at[len(head)], note="output has more lines"
            )
        return found
    cursor = len(head)
    tail_at = len(got) - len(tail)
    for seg in segments[1:-1]:
        if not seg:
            continue
        last = tail_at - len(seg)
        at = next((a for a in range(cursor, last + 1) if mismatch(seg, a) is None), None)
        if at is None:
            best = _closest(seg, want, got, cursor, last)
            if best is None:
                return Difference(
                    expected_index=kept[seg[0]], actual_index=None, note="output ended"
                )
            return mismatch(seg, best)
        cursor = at + len(seg)
    if tail_at < cursor:
        return Difference(
            expected_index=kept[tail[0]] if tail else None,
            actual_index=None,
            note="output ended too early",
        )
    return mismatch(tail, tail_at)


def _skeleton(line: str) -> str:
    return _SPACE.sub(" ", _NUMBER.sub("#", line.strip()))


def _closest(
    seg: Sequence[int], want: Sequence[str], got: Sequence[str], first: int, last: int
) -> int | None:
    """The start in [first, last] where most lines of `seg` keep their skeleton (None: none)."""
    best, best_score = None, -1
    for at in range(first, last + 1):
        score = sum(
            1
            for offset, index in enumerate(seg)
            if _skeleton(want[index]) == _skeleton(got[at + offset])
        )
        if score > best_score:
            best, best_score = at, score
    return best


def regenerate(expected: Sequence[str], actual: Sequence[str]) -> list[str]:
    """New expected lines from an actual output, keeping the author's `...` elisions.

    Each explicit segment keeps its length: the first is the output's first lines, the last
    its last lines, a middle one the place where most of its lines keep their shape (the
    text with numbers blanked). When the output is too short for that, all of it is shown.
    """
    actual = list(_trim(actual))
    segments = _segments(expected)
    if len(segments) == 1:
        return actual
    head, tail, middle = segments[0], segments[-1], segments[1:-1]
    if sum(len(s) for s in segments) > len(actual):
        return actual
    out = actual[: len(head)]
    cursor = len(head)
    tail_at = len(actual) - len(tail)
    for seg in middle:
        out.append(ELISION)
        if not seg:
            continue
        at = _closest(seg, expected, actual, cursor, tail_at - len(seg))
        at = cursor if at is None else at
        out.extend(actual[at : at + len(seg)])
        cursor = at + len(seg)
    out.append(ELISION)
    out.extend(actual[tail_at:])
    return out


# ---- running ------------------------------------------------------------------------------------


def shared_data_dir() -> Path | None:
    """The real data sets: $HANDEYE_SHARED_DATA, ../shared/data, or beside the main checkout."""
    candidates = []
    if os.environ.get("HANDEYE_SHARED_DATA"):
        candidates.append(Path(os.environ["HANDEYE_SHARED_DATA"]))
    candidates.append(REPO.parent / "shared" / "data")
    try:
        common = subprocess.run(
            ["git", "rev-parse", "--path-format=absolute", "--git-common-dir"],
            cwd=REPO,
            capture_output=True,
            text=True,
            check=False,
        ).stdout.strip()
    except OSError:
        common = ""
    if common:  # a git worktree: next to the main checkout
        candidates.append(Path(common).parent.parent / "shared" / "data")
    return next((c.resolve() for c in candidates if c.is_dir()), None)


def needs_shared_data(blocks: Sequence[Block]) -> bool:
    """Whether any command refers to ../shared/."""
    return any("../shared/" in c.source for b in blocks for c in b.commands)


def _package_root() -> Path:
    """The folder holding the `handeye` package the commands run: this checkout's `src/`."""
    if (REPO / "src" / "handeye" / "__init__.py").is_file():
        return REPO / "src"
    import handeye

    return Path(handeye.__file__).resolve().parents[1]


@dataclass(kw_only=True)
class Session:
    """The temporary folder a document's commands run in.

    `T/work` is the working directory, `T/shared/data` links to the real data sets (so
    `../shared/data/...` works as in a checkout), `T/bin` holds `handeye`, `python` and
    `python3`, which run this interpreter with this checkout's `handeye` package.
    """

    root: Path
    shared: Path | None
    env: dict[str, str] = field(default_factory=dict)
    python: subprocess.Popen[str] | None = None
    server: subprocess.Popen[bytes] | None = None

    @property
    def work(self) -> Path:
        """The working directory of every command."""
        return self.root / "work"

    def placeholders(self, text: str) -> str:
        """Replace the session's absolute paths by `/path/to`."""
        pairs = [(str(self.root), PLACEHOLDER), (os.path.realpath(self.root), PLACEHOLDER)]
        if self.shared is not None:
            pairs.append((str(self.shared), f"{PLACEHOLDER}/shared/data"))
        for old, new in sorted(set(pairs), key=lambda p: -len(p[0])):
            text = text.replace(old, new)
        return text

    def run_shell(self, command: str, options: Options) -> tuple[int, str, str]:
        """Run one command line with bash; return (exit status, stdout, stderr)."""
        if command.strip() == "make demo":
            command = "handeye demo"  # `make demo` is the set-up plus `handeye demo`
        env = dict(self.env, PYTHONUNBUFFERED="1") if options.stderr else self.env
        done = subprocess.run(
            ["bash", "-o", "pipefail", "-c", command],
            cwd=self.work,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT if options.stderr else subprocess.PIPE,
            timeout=options.timeout_s,
            check=False,
        )
        out = self.placeholders(done.stdout.decode("utf-8", errors="replace"))
        err = self.placeholders((done.stderr or b"").decode("utf-8", errors="replace"))
        return done.returncode, out, err

    def run_python(self, sources: Sequence[str]) -> list[str]:
        """Run statements in the document's Python session; return each one's stdout."""
        if self.python is None:
            self.python = subprocess.Popen(
                [sys.executable, "-c", _PY_SESSION],
                cwd=self.work,
                env=self.env,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                text=True,
                encoding="utf-8",
            )
        stdin, stdout = self.python.stdin, self.python.stdout
        if stdin is None or stdout is None:  # pragma: no cover - Popen with PIPE sets both
            msg = "python session: no pipes"
            raise DocsError(msg)
        stdin.write(json.dumps(list(sources)) + "\n")
        stdin.flush()
        reply = stdout.readline()
        if not reply:
            msg = "python session: the interpreter exited (see its stderr above)"
            raise DocsError(msg)
        return [self.placeholders(text) for text in json.loads(reply)]

    def close(self) -> None:
        """Stop the Python session and the command server."""
        if self.python is not None:
            if self.python.stdin is not None:
                self.python.stdin.close()
            self.python.wait(timeout=60)
            self.python = None
        if self.server is not None:
            self.server.terminate()
            self.server.wait(timeout=60)
            self.server = None


def _write_shim(path: Path, command: str) -> None:
    path.write_text(f'#!/bin/sh\nexec {command} "$@"\n', encoding="utf-8")
    path.chmod(0o755)


def fork_enabled() -> bool:
    """Whether `handeye` commands go through the forking command server (the default)."""
    return os.environ.get(FORK_ENV, "1") != "0"


@contextmanager
def session(keep: bool = False) -> Iterator[Session]:
    """Create a document's session folder; remove it afterwards unless `keep`."""
    root = Path(tempfile.mkdtemp(prefix="handeye-docs-"))
    shared = shared_data_dir()
    (root / "work").mkdir()
    (root / "shared").mkdir()
    if shared is not None:
        (root / "shared" / "data").symlink_to(shared, target_is_directory=True)
    bin_dir = root / "bin"
    bin_dir.mkdir()
    python = shlex.quote(sys.executable)
    socket_path = root / "handeye.sock"
    fork = fork_enabled() and len(str(socket_path)) < SOCKET_PATH_MAX
    if fork:
        client = bin_dir / "handeye-client.py"
        client.write_text(_FORK_CLIENT, encoding="utf-8")
        quoted = f"{shlex.quote(str(client))} {shlex.quote(str(socket_path))}"
        _write_shim(bin_dir / "handeye", f"{python} -S {quoted}")
    else:
        _write_shim(bin_dir / "handeye", f"{python} -m handeye")
    _write_shim(bin_dir / "python", python)
    _write_shim(bin_dir / "python3", python)
    env = dict(os.environ)
    env.update(
        PATH=os.pathsep.join([str(bin_dir), str(Path(sys.executable).parent), env.get("PATH", "")]),
        PYTHONPATH=os.pathsep.join(p for p in (str(_package_root()), env.get("PYTHONPATH")) if p),
        COLUMNS=COLUMNS,
        PYTHONIOENCODING="utf-8",
        PYTHONDONTWRITEBYTECODE="1",
    )
    env.pop("PYTHONUNBUFFERED", None)
    for name in THREAD_VARIABLES:
        env.setdefault(name, "1")
    state = Session(root=root, shared=shared, env=env)
    if fork:
        state.server = subprocess.Popen(
            [sys.executable, "-c", _FORK_SERVER, str(socket_path)],
            cwd=root / "work",
            env=env,
            stdin=subprocess.DEVNULL,
        )
    try:
        yield state
    finally:
        state.close()
        if keep:
            sys.stderr.write(f"kept the session folder {root}\n")
        else:
            shutil.rmtree(root, ignore_errors=True)


@dataclass(frozen=True, slots=True, kw_only=True)
class Outcome:
    """One command's run, compared.

    Attributes:
        command: The command.
        block: Its block.
        output: Its stdout, trailing spaces and blank lines stripped.
        status: Its exit status (0 for Python statements).
        stderr: Its stderr (shell commands; not compared).
        difference: Where the output departs from the expectation, or None.
    """

    command: Command
    block: Block
    output: tuple[str, ...]
    status: int
    stderr: str
    difference: Difference | None

    @property
    def ok(self) -> bool:
        """Whether the command exited as expected and printed what the document says."""
        return self.difference is None and self.status == self.block.options.exit


def run_block(state: Session, block: Block) -> list[Outcome]:
    """Run a block's commands in the session and compare each output."""
    if block.kind == "python":
        outputs = state.run_python([c.source for c in block.commands])
        results = [(0, text, "") for text in outputs]
    else:
        results = [state.run_shell(c.source, block.options) for c in block.commands]
    outcomes = []
    for command, (status, out, err) in zip(block.commands, results, strict=True):
        lines = _trim(out.split("\n"))
        outcomes.append(
            Outcome(
                command=command,
                block=block,
                output=lines,
                status=status,
                stderr=err,
                difference=compare(command.expected, lines, block.options),
            )
        )
    return outcomes


@dataclass(frozen=True, slots=True, kw_only=True)
class DocumentRun:
    """Every block of one document, run.

    Attributes:
        path: The document.
        text: Its text when it was read.
        blocks: Its blocks with commands.
        outcomes: One per command of the blocks not skipped.
        skipped: Why the whole document was not run (None: it was).
    """

    path: Path
    text: str
    blocks: tuple[Block, ...]
    outcomes: tuple[Outcome, ...]
    skipped: str | None = None

    @property
    def failures(self) -> tuple[Outcome, ...]:
        """The outcomes that do not match."""
        return tuple(o for o in self.outcomes if not o.ok)


def display_name(path: Path) -> str:
    """The path relative to the repository when inside it."""
    try:
        return str(path.resolve().relative_to(REPO))
    except ValueError:
        return str(path)


def run_document(path: Path, *, keep: bool = False, log: IO[str] | None = None) -> DocumentRun:
    """Run every block of a document in one session, in document order."""
    text = path.read_text(encoding="utf-8")
    name = display_name(path)
    blocks = parse_blocks(text, name)
    if needs_shared_data(blocks) and shared_data_dir() is None:
        why = "the shared data sets (../shared/data or $HANDEYE_SHARED_DATA) are missing"
        return DocumentRun(path=path, text=text, blocks=blocks, outcomes=(), skipped=why)
    outcomes: list[Outcome] = []
    with session(keep=keep) as state:
        for block in blocks:
            if block.options.skip is not None:
                continue
            if log is not None:
                first = block.commands[0].source.split("\n")[0]
                log.write(f"{name}:{block.line}: {first}\n")
            outcomes.extend(run_block(state, block))
    return DocumentRun(path=path, text=text, blocks=blocks, outcomes=tuple(outcomes))


def describe(outcome: Outcome, path: Path) -> str:
    """A readable report of a mismatch: file, block line, first differing line and a diff."""
    name = display_name(path)
    command, block = outcome.command, outcome.block
    first = command.source.split("\n")[0]
    head = f"{name}:{command.line}: (block at line {block.line}) `{first}`"
    if outcome.status != block.options.exit:
        tail = "\n".join(outcome.stderr.rstrip().split("\n")[-15:])
        return (
            f"{head}: exit status {outcome.status}, expected {block.options.exit}\n"
            f"stderr:\n{tail}\nstdout:\n" + "\n".join(outcome.output[:15])
        )
    diff = outcome.difference
    if diff is None:
        return f"{head}: ok"
    if diff.expected_index is not None:
        where = f"line {command.output_line + diff.expected_index}"
        want = command.expected[diff.expected_index]
    else:
        where = f"after line {command.output_line + len(command.expected) - 1}"
        want = "(nothing)"
    got = outcome.output[diff.actual_index] if diff.actual_index is not None else "(nothing)"
    lines = difflib.unified_diff(
        list(command.expected),
        regenerate(command.expected, outcome.output),
        "documented",
        "regenerated",
        lineterm="",
        n=2,
    )
    shown = list(lines)[:60]
    return (
        f"{head}: {diff.note} at {where}\n  expected: {want}\n  printed:  {got}\n"
        + "\n".join(shown)
        + f"\n(regenerate: python scripts/update_docs.py {name})"
    )


def _render_body(block: Block, outputs: dict[int, list[str]], lines: Sequence[str]) -> list[str]:
    """The block's body lines with the outputs of some of its commands replaced."""
    body: list[str] = []
    for index, command in enumerate(block.commands):
        stop = (
            block.commands[index + 1].line - 1 if index + 1 < len(block.commands) else block.body[1]
        )
        body.extend(lines[command.line - 1 : command.output_line - 1])  # the prompt lines
        region = lines[command.output_line - 1 : stop]
        if index not in outputs:
            body.extend(region)
            continue
        body.extend(outputs[index])
        if region and not region[-1].strip() and index + 1 < len(block.commands):
            body.append("")  # keep the blank line before the next command
    return body


def updated_text(run: DocumentRun, *, every: bool = False) -> str:
    """The document with every mismatching output (or, with `every`, every output) replaced.

    A command whose exit status is not the expected one is left alone (it needs a person).
    """
    lines = run.text.split("\n")
    changes: dict[int, dict[int, list[str]]] = {}
    for outcome in run.outcomes if every else run.failures:
        if outcome.status != outcome.block.options.exit:
            continue
        index = outcome.block.commands.index(outcome.command)
        changes.setdefault(outcome.block.line, {})[index] = regenerate(
            outcome.command.expected, outcome.output
        )
    for block in sorted(run.blocks, key=lambda b: -b.line):
        if block.line in changes:
            start, stop = block.body
            lines[start:stop] = _render_body(block, changes[block.line], lines)
    return "\n".join(lines)


def document_paths(names: Sequence[str] = ()) -> list[Path]:
    """The given documents, or README.md and docs/*.md."""
    if names:
        return [Path(n).resolve() for n in names]
    paths: list[Path] = []
    for pattern in DOC_FILES:
        paths.extend(sorted(REPO.glob(pattern)))
    return paths


def iter_failures(run: DocumentRun) -> Iterator[str]:
    """Readable reports of a document's mismatches."""
    for outcome in run.failures:
        yield describe(outcome, run.path)


__all__ = [
    "Block",
    "Command",
    "Difference",
    "DocsError",
    "DocumentRun",
    "Options",
    "Outcome",
    "Session",
    "compare",
    "describe",
    "document_paths",
    "iter_failures",
    "lines_match",
    "numbers_match",
    "parse_blocks",
    "regenerate",
    "run_document",
    "session",
    "shared_data_dir",
    "updated_text",
]
