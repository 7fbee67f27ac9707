"""Dependencies point downward (ARCHITECTURE.md): the core never imports an edge.

The core is the library every front end shares; the edges sit above it and may import it,
never the reverse. `io` counts as an edge of the core (file formats, units of other tools:
ARCHITECTURE puts it above planning, sim and session), and `io` itself imports none of the
front ends (`ros`, `cli`, `viam`, `session`, `report`): ROS bags are read by `handeye.ros`,
which uses `io`'s helpers, not the other way round.

Two checks, each naming the module and what it imports:

- static: every module is parsed with `ast`; every `import`, `from ... import` (also inside
  functions and `if TYPE_CHECKING:` blocks, relative ones resolved) and
  `importlib.import_module("...")` with a constant name counts;
- dynamic: a fresh interpreter imports every core module and must not end with an edge module
  in `sys.modules` (which also catches imports the parser cannot see); an import hook names,
  for each edge module loaded, the nearest core module (and line) on the call stack.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "handeye"

CORE = frozenset(
    {
        "__init__",
        "_arrays",
        "_lazy",
        "_types",
        "calibration",
        "camera",
        "choices",
        "dataset",
        "diagnosis",
        "errors",
        "evaluation",
        "files",
        "geometry",
        "intrinsics",
        "kinematics",
        "pipeline",
        "planning",
        "quality",
        "setup",
        "streams",
        "solvers",
        "targets",
        "units",
        "verification",
    }
)
"""Top-level modules and packages of the core (the package root is imported with any of them)."""

EDGES = frozenset({"api", "cli", "io", "report", "ros", "session", "sim", "viam"})
"""What the core must not import: the front ends, the simulator, file formats and the facade."""

IO_MUST_NOT_IMPORT = frozenset({"cli", "report", "ros", "session", "viam"})
"""The layers above `io`."""

ENTRY_POINTS = frozenset({"__main__"})
"""Top-level modules outside both lists (`python -m handeye` runs the CLI)."""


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


def violations(units: Iterable[str], forbidden: frozenset[str]) -> list[str]:
    """`handeye.x (src/handeye/x.py:12) imports handeye.io.options` for each forbidden import."""
    found = []
    for path in _files(units):
        module = module_name(path)
        source = path.read_text(encoding="utf-8")
        for line, imported in imported_modules(
            source, module, is_package=path.name == "__init__.py"
        ):
            if top_level(imported) in forbidden:
                where = f"{path.relative_to(SRC.parent.parent)}:{line}"
                found.append(f"{module} ({where}) imports {imported}")
    return sorted(set(found))


_SPY = """
import importlib, json, sys

EDGES = set(json.loads(sys.argv[1]))


def is_edge(name):
    parts = name.split(".")
    return parts[0] == "handeye" and len(parts) > 1 and parts[1] in EDGES


class Spy:
    # Sees each module's first import; blames the nearest core module on the call stack.
    loads = []

    def find_spec(self, name, path=None, target=None):
        if is_edge(name):
            frame = sys._getframe(1)
            while frame is not None:
                module = frame.f_globals.get("__name__", "")
                if (module == "handeye" or module.startswith("handeye.")) and not is_edge(module):
                    Spy.loads.append(f"{module} (line {frame.f_lineno}) loads {name}")
                    break
                frame = frame.f_back
        return None


sys.meta_path.insert(0, Spy())
for name in json.loads(sys.argv[2]):
    importlib.import_module(name)
if len(sys.argv) > 3:  # the spy's own test: code run as if it were the core module handeye.probe
    exec(compile(sys.argv[3], "probe.py", "exec"), {"__name__": "handeye.probe"})
loaded = sorted(m for m in sys.modules if is_edge(m))
print(json.dumps({"loaded": loaded, "loads": sorted(set(Spy.loads))}))
"""


def _fresh_import(modules: list[str], *, probe: str | None = None) -> tuple[list[str], list[str]]:
    """Import `modules` in a fresh interpreter: edge modules loaded, and who loaded each."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC.parent), env.get("PYTHONPATH", "")])
    argv = [sys.executable, "-c", _SPY, json.dumps(sorted(EDGES)), json.dumps(modules)]
    argv += [probe] if probe is not None else []
    done = subprocess.run(argv, capture_output=True, text=True, env=env, check=False)
    assert done.returncode == 0, f"importing the core failed:\n{done.stderr}"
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
        if top_level(name) in EDGES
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


def test_layers_every_top_level_module_is_classified():
    names = {p.stem for p in SRC.glob("*.py")} | {
        p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").is_file()
    }
    assert CORE.isdisjoint(EDGES)
    unclassified = sorted(names - CORE - EDGES - ENTRY_POINTS)
    assert not unclassified, f"classify these as core or edge in {__file__}: {unclassified}"


# ---- the rules --------------------------------------------------------------------------------


def test_layers_core_imports_no_edge_statically():
    files = _files(CORE)
    assert SRC / "pipeline.py" in files
    assert SRC / "solvers" / "bundle" / "_solve.py" in files
    found = violations(CORE, EDGES)
    assert not found, f"the core imports an edge ({', '.join(sorted(EDGES))}):\n" + "\n".join(found)


def test_layers_io_imports_no_front_end_statically():
    found = violations({"io"}, IO_MUST_NOT_IMPORT)
    assert not found, (
        f"io imports a layer above it ({', '.join(sorted(IO_MUST_NOT_IMPORT))}):\n"
        + "\n".join(found)
    )


def test_layers_core_imports_no_edge_at_run_time():
    modules = sorted({module_name(p) for p in _files(CORE)})
    assert "handeye.pipeline" in modules
    loaded, loads = _fresh_import(modules)
    assert not loaded, "the core loads edge modules in a fresh interpreter:\n" + "\n".join(
        loads or loaded
    )


def test_layers_run_time_check_names_who_loads_an_edge():
    # Edges imported by the test's own interpreter blame no core module; an edge imported
    # from a core module's code (here a probe running as `handeye.probe`) is named with it.
    probe = "import handeye.camera\n\ndef later():\n    import handeye.io.options\n\nlater()\n"
    loaded, loads = _fresh_import(["handeye.cli.main"], probe=probe)
    assert {"handeye.cli.main", "handeye.io", "handeye.io.options"} <= set(loaded)
    assert [line for line in loads if "handeye.io.options" in line] == [
        "handeye.probe (line 4) loads handeye.io.options"
    ]
    assert all(line.startswith("handeye.probe ") for line in loads)
