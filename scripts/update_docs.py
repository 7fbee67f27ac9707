"""Re-run the output blocks of README.md and docs/*.md and rewrite the outputs that drifted.

Usage:
    python scripts/update_docs.py             # every document; rewrite what drifted
    python scripts/update_docs.py --check     # report drift, write nothing (exit 1 on drift)
    python scripts/update_docs.py README.md docs/cli.md
    python scripts/update_docs.py --all README.md   # also refresh outputs within tolerance

Each document's blocks run in one temporary session folder, in document order, exactly as
`tests/test_docs.py` runs them (the block syntax is documented there). An output that still
matches within its block's tolerance is left as written; one that does not is replaced by what
the command printed now, keeping the author's `...` elisions. Commands that exit with another
status than the block expects are reported and left alone. Prose is never touched.
HANDEYE_DOCS_FORK=0 runs every `handeye` command as a fresh process (slower; same output).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]


def _harness() -> Any:
    """Import `tests/helpers/docs_blocks.py` (the harness the docs test uses)."""
    sys.path.insert(0, str(REPO / "tests"))
    return importlib.import_module("helpers.docs_blocks")


def main(argv: list[str] | None = None) -> int:
    """Run the documents' blocks; rewrite (or, with --check, report) the drifted outputs."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("files", nargs="*", help="documents (default: README.md docs/*.md)")
    parser.add_argument("--check", action="store_true", help="report drift, do not write")
    parser.add_argument("--jobs", type=int, default=2, help="documents run at once (default 2)")
    parser.add_argument(
        "--all",
        action="store_true",
        help="rewrite every output, also those within tolerance (e.g. to refresh wall times)",
    )
    parser.add_argument("--keep", action="store_true", help="keep the session folders")
    parser.add_argument("-q", "--quiet", action="store_true", help="do not list the blocks run")
    args = parser.parse_args(argv)
    docs = _harness()
    paths = docs.document_paths(args.files)
    log = None if args.quiet else sys.stderr

    def run(path: Path) -> Any:
        return docs.run_document(path, keep=args.keep, log=log)

    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        runs = list(pool.map(run, paths))
    status = 0
    for result in runs:
        name = docs.display_name(result.path)
        if result.skipped:
            print(f"{name}: not run: {result.skipped}")
            status = 1
            continue
        failures = result.failures
        broken = [o for o in failures if o.status != o.block.options.exit]
        shown = failures if args.check else broken
        for outcome in shown:
            print(docs.describe(outcome, result.path) + "\n")
        if shown:
            status = 1
        changed = result.outcomes if args.all else failures
        rewritten = 0 if args.check else len(changed) - len(broken)
        if rewritten:
            text = docs.updated_text(result, every=args.all)
            rewritten = rewritten if text != result.text else 0
            result.path.write_text(text, encoding="utf-8")
        n_commands = len(result.outcomes)
        if args.check:
            state = f"{len(failures)} of {n_commands} outputs differ" if failures else "up to date"
        else:
            state = f"{rewritten} of {n_commands} outputs rewritten" if rewritten else "up to date"
            if broken:
                state += f"; {len(broken)} commands failed (left as written)"
        print(f"{name}: {state}")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
