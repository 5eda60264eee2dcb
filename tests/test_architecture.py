"""The package's layering, checked from source with `ast` (nothing of chomp_jax is imported).

Data flows one way: problem -> costs -> planner step -> solve -> result -> runtime -> CLI/report.
A module may import only modules of its own or a lower layer; `chomp_jax/__init__.py` (the flat
public API) sits just below `app`. Run `python tests/test_architecture.py` for a summary.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Layer number -> module patterns ("x.*" matches the package x and everything under it).
LAYERS: dict[float, tuple[str, ...]] = {
    0: ("chomp_jax._pytree", "chomp_jax.numerics", "chomp_jax._xla", "chomp_jax.data"),
    1: ("chomp_jax.linalg.*", "chomp_jax.smoothness", "chomp_jax.geometry.*"),
    2: ("chomp_jax.robots.*", "chomp_jax.trajectory", "chomp_jax.timing.*"),
    2.5: ("chomp_jax.goals.pose", "chomp_jax.goals.kinds"),  # goal types, on link frames
    3: ("chomp_jax.problems.*", "chomp_jax.collision.*"),
    4: ("chomp_jax.costs", "chomp_jax.terms"),  # built-in costs; user cost terms as data
    4.5: ("chomp_jax.goals.ik",),  # batched IK on the costs' collision model
    5: ("chomp_jax.planners.*",),
    6: ("chomp_jax.solver.*",),
    6.5: ("chomp_jax.goals.*",),  # plan_to_pose: IK goals through solve
    7: ("chomp_jax.runtime.*",),
    7.5: ("chomp_jax",),  # the flat public API: anything but app
    8: ("chomp_jax.app.*", "chomp_jax.__main__"),
}


def module_files(root: Path, package: str) -> dict[str, Path]:
    """Map every module of `package` (a folder under `root`) to its file."""
    modules = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = path
    return modules


def imports_of(path: Path, module: str, known: set[str], package: str) -> set[str]:
    """Modules of `package` that `module` imports anywhere in its file (function-local too).

    `from p import x` resolves to `p.x` when that is a module, else to `p`.
    """
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: climb from the module's own package
                anchor = module.split(".")[: len(module.split(".")) - node.level + is_pkg]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                found.add(sub if sub in known else base)
    return {m for m in found if m == package or m.startswith(package + ".")} - {module}


def import_graph(root: Path, package: str) -> dict[str, set[str]]:
    """The import graph of `package`'s modules, restricted to `package`."""
    files = module_files(root, package)
    return {m: imports_of(p, m, set(files), package) for m, p in files.items()}


def layer_of(module: str, layers: dict[float, tuple[str, ...]]) -> float | None:
    """The layer `module` belongs to (most specific pattern wins), or None."""
    best = None
    for layer, patterns in layers.items():
        for pat in patterns:
            base = pat.removesuffix(".*")
            hit = module == base or (pat.endswith(".*") and module.startswith(base + "."))
            if hit and (best is None or len(base) > best[0]):
                best = (len(base), layer)
    return None if best is None else best[1]


def upward_edges(graph: dict[str, set[str]], layers) -> list[tuple[str, str, float, float]]:
    """Edges `a -> b` where b's layer is above a's (unassigned modules are skipped)."""
    out = []
    for a in sorted(graph):
        for b in sorted(graph[a]):
            la, lb = layer_of(a, layers), layer_of(b, layers)
            if la is not None and lb is not None and lb > la:
                out.append((a, b, la, lb))
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One concrete cycle per strongly connected component of more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    comps: list[set[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while (w := stack.pop()) != v:
                comp.add(w)
            comps.append(comp | {v})

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    out = []
    for comp in (c for c in comps if len(c) > 1):
        start = min(comp)
        paths = {start: [start]}
        frontier = [start]
        while frontier:  # breadth-first inside the component, back to `start`
            v = frontier.pop(0)
            nxt = sorted(w for w in graph[v] if w in comp)
            if start in nxt:
                out.append(paths[v] + [start])
                break
            for w in nxt:
                if w not in paths:
                    paths[w] = paths[v] + [w]
                    frontier.append(w)
    return sorted(out)


def fmt(layer: float) -> str:
    return "public API" if layer == 7.5 else f"{layer:g}"


def private_imports(path: Path) -> list[str]:
    """Imports in a script that reach something private (`_x`, dunders like `__future__` aside)."""

    def private(name: str) -> bool:
        return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))

    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [(a.name, a.name.split(".")) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            names = [(f"{mod}.{a.name}", mod.split(".") + [a.name]) for a in node.names]
        else:
            continue
        where = f"{path.parent.name}/{path.name}:{node.lineno}"
        out += [f"{where}: {n}" for n, parts in names if any(map(private, parts))]
    return out


# ---------------------------------------------------------------------------------------------


def test_every_module_has_a_layer():
    missing = sorted(m for m in import_graph(ROOT, "chomp_jax") if layer_of(m, LAYERS) is None)
    where = f"add them to LAYERS in {Path(__file__).name}"
    assert not missing, f"modules outside the layer table ({where}): {missing}"


def test_no_upward_imports():
    bad = upward_edges(import_graph(ROOT, "chomp_jax"), LAYERS)
    lines = [f"{a} -> {b} (layer {fmt(i)} -> {fmt(j)})" for a, b, i, j in bad]
    assert not bad, "imports of a higher layer:\n  " + "\n  ".join(lines)


def test_no_import_cycles():
    found = cycles(import_graph(ROOT, "chomp_jax"))
    assert not found, "import cycles:\n  " + "\n  ".join(" -> ".join(c) for c in found)


def test_scripts_import_nothing_private():
    scripts = sorted([*ROOT.glob("experiments/*.py"), *ROOT.glob("benchmarks/*.py")])
    bad = [hit for path in scripts for hit in private_imports(path)]
    assert not bad, "private imports in experiments/benchmarks:\n  " + "\n  ".join(bad)


def test_checker_finds_a_planted_cycle_and_upward_import(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("VERSION = 1\n")
    (pkg / "low.py").write_text("def f():\n    from pkg.sub import high\n")  # local, upward
    (pkg / "sub" / "__init__.py").write_text("from . import high\n")  # relative
    (pkg / "sub" / "high.py").write_text("import pkg.sub.other\nfrom pkg import VERSION\n")
    (pkg / "sub" / "other.py").write_text("def g():\n    from .high import thing\n")  # cycle
    (tmp_path / "script.py").write_text("from pkg.low import _secret\nimport pkg._x\nimport os\n")
    layers = {0: ("pkg", "pkg.low"), 1: ("pkg.sub.*",)}
    graph = import_graph(tmp_path, "pkg")
    assert graph == {
        "pkg": set(),
        "pkg.low": {"pkg.sub.high"},
        "pkg.sub": {"pkg.sub.high"},
        "pkg.sub.high": {"pkg.sub.other", "pkg"},
        "pkg.sub.other": {"pkg.sub.high"},
    }
    assert upward_edges(graph, layers) == [("pkg.low", "pkg.sub.high", 0, 1)]
    assert cycles(graph) == [["pkg.sub.high", "pkg.sub.other", "pkg.sub.high"]]
    assert layer_of("pkg.elsewhere", layers) is None
    assert layer_of("pkg.sub.deep.x", layers) == 1
    assert private_imports(tmp_path / "script.py") == [
        f"{tmp_path.name}/script.py:1: pkg.low._secret",
        f"{tmp_path.name}/script.py:2: pkg._x",
    ]


if __name__ == "__main__":
    graph = import_graph(ROOT, "chomp_jax")
    files = module_files(ROOT, "chomp_jax")
    sizes = sorted(((len(p.read_text().splitlines()), m) for m, p in files.items()), reverse=True)
    print(f"{len(files)} modules, {sum(n for n, _ in sizes)} lines; largest:")
    for n, m in sizes[:10]:
        print(f"  {n:6d}  {m}")
    found, bad = cycles(graph), upward_edges(graph, LAYERS)
    print(f"cycles: {len(found)}")
    for c in found:
        print("  " + " -> ".join(c))
    print(f"upward edges: {len(bad)}")
    for a, b, i, j in bad:
        print(f"  {a} -> {b} (layer {fmt(i)} -> {fmt(j)})")
    unassigned = sorted(m for m in graph if layer_of(m, LAYERS) is None)
    print(f"modules without a layer: {len(unassigned)} {unassigned if unassigned else ''}")
