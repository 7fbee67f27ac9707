"""Guards for STYLE.md rules that a linter does not check.

- §3: non-SI suffixes (`_mm`, `_deg`) appear in identifiers only in `units.py`, `io/`, `cli/`
  and `viam/`; the rest of the core uses metres and radians.
- §1: every (sub)package `__init__.py` re-exports an explicit `__all__`.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import handeye.units

SRC = Path(__file__).resolve().parents[1] / "src" / "handeye"

EDGE_FILES = {"units.py"}
"""Files (relative to src/handeye) allowed to carry non-SI names."""

EDGE_DIRS = {"io", "cli", "viam"}
"""Top-level subpackages allowed to carry non-SI names."""

NON_SI_SEGMENTS = {"mm", "deg"}
"""Identifier segments (between underscores, case-insensitive) that name a non-SI unit."""

SANCTIONED_CONVERSIONS = frozenset(handeye.units.__all__)
"""`units.py`'s own names (`rad_from_deg`, `mm_from_m`, ...): the sanctioned way to convert."""

_SEGMENT_SPLIT = re.compile(r"_+")


def non_si_names(source: str) -> list[tuple[int, str]]:
    """Return (line, identifier) for each NAME token with a `mm` or `deg` segment.

    Only real identifiers count: strings, comments and docstrings are other token types.
    `is_degenerate`, `np.deg2rad` and the converters of `units.py` (`rad_from_deg`) do not
    match; `square_mm`, `theta_deg_max`, `MM_TOL` do.
    """
    hits = []
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type != tokenize.NAME or token.string in SANCTIONED_CONVERSIONS:
            continue
        segments = {s.lower() for s in _SEGMENT_SPLIT.split(token.string) if s}
        if segments & NON_SI_SEGMENTS:
            hits.append((token.start[0], token.string))
    return hits


def _core_files() -> list[Path]:
    files = []
    for path in sorted(SRC.rglob("*.py")):
        relative = path.relative_to(SRC)
        if relative.parts[0] in EDGE_DIRS or str(relative) in EDGE_FILES:
            continue
        files.append(path)
    return files


def test_style_checker_finds_identifiers_not_strings_or_comments():
    source = (
        "square_mm = 25.0  # side_deg in a comment\n"
        'label = "offset_mm"\n'
        "def f(theta_deg_max, is_degenerate):\n"
        '    """Doc mentions rot_deg."""\n'
        "    return np.deg2rad(theta_deg_max) + rad_from_deg(MM_TOL)\n"
    )
    assert non_si_names(source) == [
        (1, "square_mm"),
        (3, "theta_deg_max"),
        (5, "theta_deg_max"),
        (5, "MM_TOL"),
    ]


def test_style_core_has_no_non_si_identifiers():
    files = _core_files()
    assert any(p.name == "pose.py" for p in files)  # the walk reaches the core
    offenders = [
        f"{path.relative_to(SRC.parent)}:{line}: {name}"
        for path in files
        for line, name in non_si_names(path.read_text(encoding="utf-8"))
    ]
    assert not offenders, (
        "non-SI identifiers outside units.py, io/, cli/, viam/ (STYLE §3):\n" + "\n".join(offenders)
    )


def _lazy_names(tree: ast.Module) -> set[str]:
    """String keys of module-level dicts, when the module resolves names in `__getattr__`."""
    has_getattr = any(
        isinstance(node, ast.FunctionDef) and node.name == "__getattr__" for node in tree.body
    )
    if not has_getattr:
        return set()
    keys: set[str] = set()
    for node in tree.body:
        value = node.value if isinstance(node, ast.Assign | ast.AnnAssign) else None
        if isinstance(value, ast.Dict):
            keys.update(k.value for k in value.keys if isinstance(k, ast.Constant))
    return {k for k in keys if isinstance(k, str)}


def _module_bindings(tree: ast.Module) -> set[str]:
    names: set[str] = _lazy_names(tree)
    for node in tree.body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            names.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.add(node.name)
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            names.update(t.id for t in targets if isinstance(t, ast.Name))
    return names


def _declared_all(tree: ast.Module) -> list[str] | None:
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets, value = node.targets, node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            targets, value = [node.target], node.value
        else:
            continue
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            return [str(name) for name in ast.literal_eval(value)]
    return None


def test_style_every_package_init_defines_all():
    inits = sorted(SRC.rglob("__init__.py"))
    assert SRC / "__init__.py" in inits
    problems = []
    for path in inits:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        exported = _declared_all(tree)
        where = path.relative_to(SRC.parent)
        if exported is None:
            problems.append(f"{where}: no __all__")
            continue
        missing = sorted(set(exported) - _module_bindings(tree) - {"__version__"})
        if missing:
            problems.append(f"{where}: __all__ names not defined or imported: {missing}")
    assert not problems, "\n".join(problems)


def test_style_every_source_directory_is_a_package():
    directories = {p.parent for p in SRC.rglob("*.py") if "__pycache__" not in p.parts}
    missing = sorted(
        str(d.relative_to(SRC.parent)) for d in directories if not (d / "__init__.py").exists()
    )
    assert not missing, f"directories with modules but no __init__.py: {missing}"
