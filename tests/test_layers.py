"""Dependencies point downward (docs/design.md, "The map"): each layer imports only those below it.

The core is a stack of tiers (`TIERS`, bottom first): foundations, geometry, targets and
kinematics, the camera, what comes in (`data`), the solvers, the quality of one fit, the one
path (`calibration`), held-out checks (`validation`), planning, capture (`session`), file
formats (`io`). A module may import its own tier and the tiers below, never one above. Above
the core stand the front ends side by side (`FRONT_ENDS`: report, sim, ros, viam and the Python
facade `api`); none of them imports another or the CLI, which alone may import them all.

Two checks, each naming the module and what it imports:

- static: every module is parsed with `ast`; every `import`, `from ... import` (also inside
  functions and `if TYPE_CHECKING:` blocks, relative ones resolved) and
  `importlib.import_module("...")` with a constant name counts;
- dynamic: a fresh interpreter imports every module of a layer and must not end with a module
  of a layer it may not import in `sys.modules` (which also catches imports the parser cannot
  see); an import hook names, for each such module loaded, the nearest module of the layer
  (and line) on the call stack.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "handeye"

TIERS: tuple[frozenset[str], ...] = (
    frozenset(
        {
            "__init__",
            "_arrays",
            "_lazy",
            "_types",
            "choices",
            "errors",
            "files",
            "findings",
            "units",
        }
    ),
    frozenset({"geometry"}),
    frozenset({"targets", "kinematics"}),
    frozenset({"camera"}),
    frozenset({"data"}),
    frozenset({"solvers"}),
    frozenset({"quality"}),
    frozenset({"calibration"}),
    frozenset({"validation"}),
    frozenset({"planning"}),
    frozenset({"session"}),
    frozenset({"io"}),
)
"""The core's tiers, bottom first (the package root is imported with any of them)."""

CORE = frozenset().union(*TIERS)
"""Every top-level module and package of the core."""

FRONT_ENDS = frozenset({"api", "report", "ros", "sim", "viam"})
"""Above the core, side by side: none imports another or the CLI."""

SHELL = frozenset({"cli", "__main__"})
"""The command line (and `python -m handeye`), which may import everything."""

EDGES = FRONT_ENDS | SHELL
"""What the core must not import."""


def tier_of(unit: str) -> int:
    """The index of a core unit's tier in `TIERS`."""
    return next(k for k, tier in enumerate(TIERS) if unit in tier)


def above(unit: str) -> frozenset[str]:
    """What `unit` must not import: higher tiers and every edge (core), or the other edges."""
    if unit in CORE:
        return frozenset().union(*TIERS[tier_of(unit) + 1 :]) | EDGES
    if unit in FRONT_ENDS:
        return (FRONT_ENDS - {unit}) | SHELL
    return frozenset()


def top_level(module: str) -> str | None:
    """`handeye.io.options` -> `io`; None for modules outside the package."""
    parts = module.split(".")
    if parts[0] != "handeye":
        return None
    return parts[1] if len(parts) > 1 else "__init__"


def module_name(path: Path) -> str:
    """`src/handeye/io/options.py` -> `handeye.io.options` (a package is its `__init__`)."""
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str, module: str, *, is_package: bool) -> Iterator[tuple[int, str]]:
    """Yield (line, module) for every import in `source`, wherever it stands.

    `from a import b` yields `a` and `a.b` (b may be a submodule); relative imports are
    resolved against `module`; `importlib.import_module("x")` with a constant counts as
    importing `x`.
    """
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            yield node.lineno, base
            for alias in node.names:
                yield node.lineno, f"{base}.{alias.name}"
        elif isinstance(node, ast.Call):
            func = node.func
            name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
            first = node.args[0] if node.args else None
            constant = first.value if isinstance(first, ast.Constant) else None
            if name == "import_module" and isinstance(constant, str):
                yield node.lineno, constant


def _files(units: Iterable[str]) -> list[Path]:
    files: list[Path] = []
    for unit in sorted(units):
        if unit == "__init__":
            files.append(SRC / "__init__.py")
        elif (SRC / unit).is_dir():
            files.extend(sorted(p for p in (SRC / unit).rglob("*.py")))
        else:
            files.append(SRC / f"{unit}.py")
    return files


def source_violations(source: str, module: str, *, is_package: bool, where: str) -> list[str]:
    """The forbidden imports of one module's source (`above` its unit)."""
    banned = above(top_level(module) or "")
    return [
        f"{module} ({where}:{line}) imports {imported}"
        for line, imported in imported_modules(source, module, is_package=is_package)
        if top_level(imported) in banned
    ]


def violations(units: Iterable[str]) -> list[str]:
    """`handeye.x (src/handeye/x.py:12) imports handeye.io.options` for each forbidden import."""
    found = []
    for path in _files(units):
        found += source_violations(
            path.read_text(encoding="utf-8"),
            module_name(path),
            is_package=path.name == "__init__.py",
            where=str(path.relative_to(SRC.parent.parent)),
        )
    return sorted(set(found))


_SPY = """
import importlib, json, sys

LAYERS = [set(layer) for layer in json.loads(sys.argv[1])]  # imported in this order
BANNED = [set(b) for b in json.loads(sys.argv[2])]  # what each layer must not load


def unit(name):
    parts = name.split(".")
    return parts[1] if parts[0] == "handeye" and len(parts) > 1 else None


class Spy:
    # Sees each module's first import; blames the nearest module of the layer being imported.
    layer = 0
    loads = []

    def find_spec(self, name, path=None, target=None):
        if unit(name) in BANNED[Spy.layer]:
            frame = sys._getframe(1)
            while frame is not None:
                module = frame.f_globals.get("__name__", "")
                if unit(module) in LAYERS[Spy.layer] or module == "handeye.probe":
                    Spy.loads.append(f"{module} (line {frame.f_lineno}) loads {name}")
                    break
                frame = frame.f_back
        return None


sys.meta_path.insert(0, Spy())
modules = json.loads(sys.argv[3])
loaded = []
for k, layer in enumerate(LAYERS):
    Spy.layer = k
    for name in modules:
        if unit(name) in layer or (name == "handeye" and "__init__" in layer):
            importlib.import_module(name)
    if len(sys.argv) > 4 and k == len(LAYERS) - 1:  # the spy's own test: a probe module's code
        exec(compile(sys.argv[4], "probe.py", "exec"), {"__name__": "handeye.probe"})
    loaded += [m for m in sys.modules if unit(m) in BANNED[k]]
print(json.dumps({"loaded": sorted(set(loaded)), "loads": sorted(set(Spy.loads))}))
"""


def _fresh_import(
    layers: list[frozenset[str]],
    banned: list[frozenset[str]],
    *,
    probe: str | None = None,
) -> tuple[list[str], list[str]]:
    """Import each layer's modules in turn in a fresh interpreter; after each, what it loaded
    of what it must not (`banned[k]`), and who loaded each."""
    modules = sorted({module_name(p) for p in _files(frozenset().union(*layers))})
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC.parent), env.get("PYTHONPATH", "")])
    argv = [sys.executable, "-c", _SPY, json.dumps([sorted(x) for x in layers])]
    argv += [json.dumps([sorted(x) for x in banned]), json.dumps(modules)]
    argv += [probe] if probe is not None else []
    done = subprocess.run(argv, capture_output=True, text=True, env=env, check=False)
    assert done.returncode == 0, f"importing the modules failed:\n{done.stderr}"
    result = json.loads(done.stdout)
    return list(result["loaded"]), list(result["loads"])


# ---- the checker itself ---------------------------------------------------------------------


def test_layers_checker_sees_every_kind_of_import():
    source = (
        "import handeye.cli.main\n"
        "from handeye import io\n"
        "from handeye.camera import CameraModel\n"
        "from .. import viam\n"
        "from ..ros.bag import import_rosbag\n"
        "def lazy():\n"
        "    from handeye.session import run_session\n"
        "    return importlib.import_module('handeye.report')\n"
        "if TYPE_CHECKING:\n"
        "    from handeye.sim.scene import SimScene\n"
    )
    found = {
        (line, name)
        for line, name in imported_modules(source, "handeye.solvers.x", is_package=False)
        if top_level(name) in above("solvers")
    }
    assert found == {
        (1, "handeye.cli.main"),
        (2, "handeye.io"),
        (4, "handeye.viam"),
        (5, "handeye.ros.bag"),
        (5, "handeye.ros.bag.import_rosbag"),
        (7, "handeye.session"),
        (7, "handeye.session.run_session"),
        (8, "handeye.report"),
        (10, "handeye.sim.scene"),
        (10, "handeye.sim.scene.SimScene"),
    }


@pytest.mark.parametrize(
    ("module", "source", "seen"),
    [
        ("handeye.ros.node", "from handeye.cli.flags import add_calibration_flags\n", True),
        ("handeye.ros.node", "def f():\n    import handeye.viam.convert\n", True),
        ("handeye.sim.x", "from handeye.report import render_report\n", True),
        ("handeye.viam.x", "from handeye import api\n", True),
        ("handeye.report.x", "from handeye.io.results import load_result\n", False),
        ("handeye.data.x", "from handeye.solvers import chain\n", True),
        ("handeye.solvers.x", "from handeye.data import Dataset\n", False),
        ("handeye.quality.x", "from handeye.calibration import Calibration\n", True),
        ("handeye.session.x", "from handeye.io.options import options_from_values\n", True),
        ("handeye.cli.x", "import handeye.viam.module\nimport handeye.ros.bag\n", False),
    ],
)
def test_layers_checker_names_an_import_against_the_order(module: str, source: str, seen: bool):
    # A front end importing another or the CLI, and a core tier importing a higher one, are
    # named; an import downward is not.
    found = source_violations(source, module, is_package=False, where="probe.py")
    assert bool(found) is seen, found


def test_layers_every_top_level_module_is_classified():
    names = {p.stem for p in SRC.glob("*.py")} | {
        p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").is_file()
    }
    assert sum(len(tier) for tier in TIERS) == len(CORE)  # each core unit in one tier
    assert CORE.isdisjoint(EDGES)
    unclassified = sorted(names - CORE - EDGES)
    assert not unclassified, f"give these a tier or a place in {__file__}: {unclassified}"
    assert not sorted((CORE | EDGES) - names), "a classified unit does not exist"


def test_layers_package_root_holds_at_most_12_modules():
    root = sorted(p.name for p in SRC.glob("*.py"))
    assert len(root) <= 12, f"{len(root)} modules at the package root: {root}"


# ---- the rules --------------------------------------------------------------------------------


def test_layers_core_imports_upward_nothing_statically():
    files = _files(CORE)
    assert SRC / "calibration" / "prepare.py" in files
    assert SRC / "solvers" / "bundle" / "_solve.py" in files
    found = violations(CORE)
    assert not found, "a core module imports a tier above its own or a front end:\n" + "\n".join(
        found
    )


def test_layers_front_ends_import_no_other_front_end_or_the_cli_statically():
    found = violations(FRONT_ENDS)
    assert not found, "a front end imports another front end or the CLI:\n" + "\n".join(found)


def test_layers_core_tiers_load_nothing_above_at_run_time():
    banned = [above(next(iter(tier))) for tier in TIERS]
    loaded, loads = _fresh_import(list(TIERS), banned)
    assert not loaded, "a core tier loads modules above it in a fresh interpreter:\n" + "\n".join(
        loads or loaded
    )


@pytest.mark.parametrize("front_end", sorted(FRONT_ENDS))
def test_layers_front_end_loads_no_other_front_end_at_run_time(front_end: str):
    loaded, loads = _fresh_import([frozenset({front_end})], [above(front_end)])
    assert not loaded, f"{front_end} loads another front end or the CLI:\n" + "\n".join(
        loads or loaded
    )


def test_layers_run_time_check_names_who_loads_an_edge():
    # Modules the layers may import blame no one; a module above loaded from a layer's code
    # (here a probe running as `handeye.probe`) is named with it.
    probe = "import handeye.camera\n\ndef later():\n    import handeye.io.options\n\nlater()\n"
    loaded, loads = _fresh_import([TIERS[0], TIERS[1]], [above("geometry")] * 2, probe=probe)
    assert {"handeye.io", "handeye.io.options"} <= set(loaded)
    assert [line for line in loads if "handeye.io.options" in line] == [
        "handeye.probe (line 4) loads handeye.io.options"
    ]
    assert all(line.startswith("handeye.probe ") for line in loads)
