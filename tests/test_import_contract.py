"""The import contract, checked statically with ``ast`` (every import counts, including those inside functions;
only ``if TYPE_CHECKING:`` imports are skipped, so no cycle can hide inside a function).

Modules sit in layers, low to high: 0 numpy-only models and controllers (and the sensor models and their schema,
which read MuJoCo's arrays but import no MuJoCo), 1 MuJoCo glue (builders, runner, logging), 2 robot specs, 3 the
run path, 4 cross-checks and experiments, 5 the public API (and the environments, cubli_mj.envs, beside it), 6 the
command line; nothing imports a higher layer and the import graph has no cycle. The controllers and the plant models
they need stay at the bottom, numpy only, so the same control code could drive hardware.
"""

from __future__ import annotations

import ast
from fnmatch import fnmatchcase
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: source folder -> the package it installs as (pyproject.toml's package-dir)
SOURCE_DIRS = {"cubli_mj": "cubli_mj", "controllers": "cubli_mj.controllers", "models": "cubli_mj.models"}
ROBOTS = sorted(p.name for p in (ROOT / "cubli_mj" / "robots").iterdir() if p.is_dir() and p.name != "__pycache__")

# (fnmatch pattern, layer, layer name); the first matching rule wins. fnmatch's * matches dots too, so the
# experiments rules come first (cubli_mj.robots.cubli.experiments.estimation is an experiment, not layer-1
# estimation glue) and the robot packages are spelled out one by one (cubli_mj.robots.* would match everything).
L0, L1, L2, L3 = "numpy-only models and controllers", "MuJoCo glue (builders, runner, logging)", \
    "robot specs", "the run path (make, Sim, Run)"
L4, L5, L6 = "cross-checks and experiments", "the public API", "the command line"
LAYER_RULES = [
    *[(p, 4, L4) for p in ("cubli_mj.robots.*.experiments", "cubli_mj.robots.*.experiments.*")],
    *[(p, 0, L0) for p in ("cubli_mj.controllers", "cubli_mj.controllers.*", "cubli_mj.params",
                           "cubli_mj.quaternion", "cubli_mj.integrate", "cubli_mj.gyrostat", "cubli_mj.resources",
                           "cubli_mj.fileio", "cubli_mj.interrupts", "cubli_mj.models", "cubli_mj.sensors", "cubli_mj.elementwise", "cubli_mj.ccompile",
                           "cubli_mj.robots.*.plant",
                           "cubli_mj.robots.*.analytic", "cubli_mj.robots.*.conventions", "cubli_mj.robots.*.eth_model",
                           "cubli_mj.robots.*.model_generated", "cubli_mj.robots.*.model_exact_generated",
                           "cubli_mj.robots.*.exact_analytic", "cubli_mj.robots.*.newton_euler")],
    *[(p, 1, L1) for p in ("cubli_mj.mjcf_util", "cubli_mj.urdf_util", "cubli_mj.native", "cubli_mj.robots.*.builder",
                           "cubli_mj.robots.*.exact",
                           "cubli_mj.robots.*.urdf", "cubli_mj.robots.*.rollers", "cubli_mj.robots.*.estimation",
                           "cubli_mj.robots.*.pivot_force", "cubli_mj.robots.*.brakes",
                           "cubli_mj.simulation", "cubli_mj.disturbances",
                           "cubli_mj.mujoco_runs", "cubli_mj.linearization", "cubli_mj.checks", "cubli_mj.plots",
                           "cubli_mj.rerun_log")],
    *[(p, 2, L2) for p in ("cubli_mj.robot", "cubli_mj.robots", "cubli_mj.robots.*.robot",
                           *(f"cubli_mj.robots.{r}" for r in ROBOTS))],
    *[(p, 3, L3) for p in ("cubli_mj.run", "cubli_mj.sim", "cubli_mj.fleet", "cubli_mj.fleet_estimation")],
    *[(p, 4, L4) for p in ("cubli_mj.robots.*.crosscheck", "cubli_mj.robots.*.crosscheck_exact",
                           "cubli_mj.robots.*.lqr_report", "cubli_mj.robots.*.pivot_report",
                           "cubli_mj.experiments", "cubli_mj.sweeps", "cubli_mj.regions")],
    *[(p, 5, L5) for p in ("cubli_mj.api", "cubli_mj", "cubli_mj.bench", "cubli_mj.envs", "cubli_mj.envs.*")],
    *[(p, 6, L6) for p in ("cubli_mj.cli", "cubli_mj.__main__", "cubli_mj.view")],
]

FORBIDDEN_IN_CONTROLLERS = {"mujoco", "dm_control", "rerun", "yourdfpy", "matplotlib"}
CONTROLLER_MAY_IMPORT = ["cubli_mj.controllers", "cubli_mj.controllers.*", "cubli_mj.params", "cubli_mj.quaternion",
                         "cubli_mj.elementwise",
                         "cubli_mj.integrate", "cubli_mj.gyrostat", "cubli_mj.robots",
                         *(f"cubli_mj.robots.{r}{sub}" for r in ("cubli", "pendulum6dof", "kugle")
                           for sub in ("", ".plant", ".analytic", ".conventions", ".eth_model", ".model_generated")),
                         "cubli_mj.robots.cubli_contact", "cubli_mj.robots.cubli_contact.analytic"]


def module_files() -> dict[str, Path]:
    """Module name -> source file, for every .py file of the installed package."""
    out = {}
    for folder, package in SOURCE_DIRS.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join([package, *parts])] = path
    return out


def is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def import_nodes(node: ast.AST):
    """Every Import/ImportFrom below ``node``, at any depth, except the bodies of ``if TYPE_CHECKING:``."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.Import, ast.ImportFrom)):
            yield child
        elif isinstance(child, ast.If) and is_type_checking(child.test):
            for other in child.orelse:
                yield from import_nodes(ast.Module(body=[other], type_ignores=[]))
        else:
            yield from import_nodes(child)


def imports_of(module: str, source: str, known: set[str], is_package: bool = False):
    """(imported module, line) for each import the source text names; relative imports resolved, and for
    ``from X import Y`` the module ``X.Y`` when it is a known module, else ``X``."""
    out = []
    for node in import_nodes(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(alias.name, node.lineno) for alias in node.names]
            continue
        base = node.module or ""
        if node.level:
            package = module.split(".")[: len(module.split(".")) - (node.level - 1 if is_package else node.level)]
            base = ".".join(package + ([node.module] if node.module else []))
        for alias in node.names:
            sub = f"{base}.{alias.name}"
            out.append((sub if sub in known else base, node.lineno))
    return list(dict.fromkeys(out))  # one edge per statement and target (from X import a, b -> X once)


def analyse():
    """(internal edges [(importer, imported, file:line)], external top-level names per module, modules)."""
    files = module_files()
    known = set(files)
    edges, external = [], {m: {} for m in files}
    for module, path in files.items():
        where = path.relative_to(ROOT)
        for target, line in imports_of(module, path.read_text(), known, path.name == "__init__.py"):
            if target == "cubli_mj" or target.startswith("cubli_mj."):
                edges.append((module, target, f"{where}:{line}"))
            else:
                external[module].setdefault(target.split(".")[0], f"{where}:{line}")
    return edges, external, files


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of ``graph`` (node -> successors)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def cycles(edges) -> list[list[str]]:
    graph = {}
    for a, b, _ in edges:
        graph.setdefault(a, set()).add(b)
    return [c for c in strongly_connected(graph) if len(c) > 1 or c[0] in graph.get(c[0], ())]


def layer_of(module: str):
    return next(((layer, name) for pattern, layer, name in LAYER_RULES if fnmatchcase(module, pattern)), None)


def fmt(edges) -> str:
    return "\n".join(f"  {a} -> {b} ({where})" for a, b, where in edges)


def test_no_import_cycles():
    edges, _, _ = analyse()
    found = cycles(edges)
    report = [f"cycle {' <-> '.join(c)}:\n" + fmt([e for e in edges if e[0] in c and e[1] in c]) for c in found]
    assert not found, "import cycles:\n" + "\n".join(report)


def test_controllers_import_no_mujoco():
    edges, external, _ = analyse()
    bad = [e for e in edges if e[0].startswith("cubli_mj.controllers")
           and not any(fnmatchcase(e[1], p) for p in CONTROLLER_MAY_IMPORT)]
    bad += [(m, name, where) for m, names in external.items() if m.startswith("cubli_mj.controllers")
            for name, where in names.items() if name in FORBIDDEN_IN_CONTROLLERS]
    assert not bad, "controllers import beyond the numpy-only bottom layer:\n" + fmt(bad)


def test_every_module_has_a_layer():
    _, _, files = analyse()
    missing = [m for m in files if layer_of(m) is None]
    assert not missing, "modules with no layer (add them to LAYER_RULES):\n" + "\n".join(f"  {m}" for m in missing)


def test_layering():
    edges, _, _ = analyse()
    bad = [e for e in edges if layer_of(e[0]) and layer_of(e[1]) and layer_of(e[0])[0] < layer_of(e[1])[0]]
    lines = [f"  {a} -> {b} ({where})  [layer {layer_of(a)[0]} -> {layer_of(b)[0]} {layer_of(b)[1]!r}]"
             for a, b, where in bad]
    assert not bad, "upward imports (a lower layer importing a higher one):\n" + "\n".join(lines)


def test_the_analyser_itself():
    edges, external, files = analyse()
    assert len(files) > 50 and len(edges) > 50
    assert "numpy" in external["cubli_mj.quaternion"]
    source = ("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import cubli_mj.cli\nelse:\n"
              "    import os\ndef f():\n    from cubli_mj import run, ROBOTS\n"
              "class C:\n    def g(self):\n        from . import sensors\n        from .. import x\n")
    known = {"cubli_mj.run", "cubli_mj.robots.kugle.sensors"}
    assert imports_of("cubli_mj.robots.kugle", source, known, is_package=True) == [
        ("typing", 1), ("os", 5), ("cubli_mj.run", 7), ("cubli_mj", 7), ("cubli_mj.robots.kugle.sensors", 10),
        ("cubli_mj.robots", 11)]
    assert cycles([("a", "b", ""), ("b", "c", ""), ("c", "a", ""), ("d", "d", ""), ("a", "e", "")]) == [
        ["a", "b", "c"], ["d"]]
    assert layer_of("cubli_mj.robots.cubli.experiments.ch8")[0] == 4
    assert layer_of("cubli_mj.robots.cubli.experiments.estimation")[0] == 4
    assert layer_of("cubli_mj.robots.cubli")[0] == 2 and layer_of("cubli_mj.robots.kugle.estimation")[0] == 1
    assert layer_of("cubli_mj")[0] == 5 and layer_of("cubli_mj.robots.cubli.scenariox") is None
