"""The import graph of the project, read from the source with ``ast``: every
``import`` at module level *and* inside functions (a function-level import that
closes a circle is still a circle), each resolved to the module it loads.

- ``solver``, ``optics`` and ``analysis`` import nothing of each other or of
  ``sulcus_lab``;
- the modules of ``sulcus_lab`` and of ``analysis`` form no import circle;
- the sub-packages of ``sulcus_lab`` import only from lower layers of
  :data:`LAYERS` (the diagram of ``docs/architecture.md``), which also rules out a
  circle between sub-packages (``compare`` <-> ``pipeline``).

Each test is checked against a small tree with a known circle and a known forbidden
import, so that a graph that misses an edge cannot pass silently.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("solver", "optics", "analysis", "sulcus_lab")
#: Layers of sulcus_lab, lowest first: a sub-package imports from its own
#: sub-package and lower layers only (docs/architecture.md draws the same).
LAYERS: tuple[tuple[str, ...], ...] = (
    ("sulcus_lab.version", "sulcus_lab.errors", "sulcus_lab.progress"),
    ("sulcus_lab.io",),
    ("sulcus_lab.log",),
    ("sulcus_lab.figures", "sulcus_lab.measured", "sulcus_lab.jobs"),
    ("sulcus_lab.report",),
    ("sulcus_lab.compare",),
    ("sulcus_lab.synth", "sulcus_lab.pipeline"),
    ("sulcus_lab.cli",),
    ("sulcus_lab", "sulcus_lab.__main__"),
)


def modules(root: Path, packages=PACKAGES) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` of ``packages`` under ``root``."""
    out = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def _targets(node: ast.AST, name: str, is_pkg: bool, known: dict) -> list[str]:
    """The project modules an import statement loads (the longest known prefix of
    each name; ``from pkg import mod`` is the module ``pkg.mod``)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:  # relative: from the package of this module
            pkg = name.split(".") if is_pkg else name.split(".")[:-1]
            pkg = pkg[: len(pkg) - node.level + 1]
            base = ".".join([*pkg, *([node.module] if node.module else [])])
        names = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base
                 for a in node.names]  # fmt: skip
    out = []
    for n in names:
        while n and n not in known:
            n = n.rpartition(".")[0]
        if n and n != name:
            out.append(n)
    return out


def import_graph(root: Path, packages=PACKAGES) -> dict[str, dict[str, int]]:
    """module -> {imported project module: line of the first such import}."""
    known = modules(root, packages)
    graph: dict[str, dict[str, int]] = {m: {} for m in known}
    for name, path in known.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        for node in ast.walk(tree):  # every level: functions, classes, branches
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for t in _targets(node, name, path.name == "__init__.py", known):
                    graph[name].setdefault(t, node.lineno)
    return graph


def cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _shown(graph, comp) -> str:
    return "; ".join(
        f"{a} -> {b} (line {graph[a][b]})" for a in comp for b in graph[a] if b in comp
    )


def sub_package(module: str) -> str:
    """``sulcus_lab.compare.caustics`` -> ``sulcus_lab.compare``; top-level modules
    (``sulcus_lab.log``) are their own; other packages by their first name."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "sulcus_lab" else parts[0]


def layer_violations(graph: dict[str, dict[str, int]]) -> list[str]:
    """Imports of a sulcus_lab sub-package from its own layer or a higher one."""
    rank = {p: i for i, layer in enumerate(LAYERS) for p in layer}
    bad = []
    for a, targets in graph.items():
        pa = sub_package(a)
        for b, line in targets.items():
            pb = sub_package(b)
            if pa == pb or not (
                a.startswith("sulcus_lab") and b.startswith("sulcus_lab")
            ):
                continue  # inside one sub-package, or not sulcus_lab -> sulcus_lab
            if pa not in rank or pb not in rank:
                bad.append(f"{a} -> {b}: {pa if pa not in rank else pb} not in LAYERS")
            elif rank[pb] >= rank[pa]:
                bad.append(f"{a} -> {b} (line {line}): layer {rank[pb]} >= {rank[pa]}")
    return bad


def foreign_imports(graph: dict[str, dict[str, int]]) -> list[str]:
    """Imports of solver, optics or analysis from another of the project's packages."""
    bad = []
    for a, targets in graph.items():
        top = a.split(".")[0]
        if top == "sulcus_lab":
            continue
        for b, line in targets.items():
            if b.split(".")[0] != top:
                bad.append(f"{a} -> {b} (line {line})")
    return bad


@pytest.fixture(scope="module")
def graph():
    return import_graph(ROOT)


def test_solver_optics_analysis_import_nothing_of_each_other_or_sulcus_lab(graph):
    assert foreign_imports(graph) == []


def test_no_import_circle_in_sulcus_lab_or_analysis(graph):
    mine = {
        a: {b: n for b, n in t.items() if b.split(".")[0] in ("sulcus_lab", "analysis")}
        for a, t in graph.items()
        if a.split(".")[0] in ("sulcus_lab", "analysis")
    }
    found = cycles(mine)
    assert not found, " | ".join(_shown(mine, c) for c in found)


def test_sulcus_lab_sub_packages_import_only_lower_layers(graph):
    assert layer_violations(graph) == []


def test_the_graph_sees_a_function_level_circle_and_a_forbidden_import(tmp_path):
    # a known tree: a circle closed by an import inside a function, a relative
    # import, and analysis importing sulcus_lab
    files = {
        "sulcus_lab/__init__.py": "",
        "sulcus_lab/compare/__init__.py": "",
        "sulcus_lab/compare/a.py": "from sulcus_lab.pipeline import b\n",
        "sulcus_lab/pipeline/__init__.py": "",
        "sulcus_lab/pipeline/b.py": "def f():\n    from ..compare.a import x\n",
        "analysis/__init__.py": "",
        "analysis/c.py": "class C:\n    def g(self):\n"
        "        import sulcus_lab.compare.a\n",
    }
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    g = import_graph(tmp_path, ("analysis", "sulcus_lab"))
    assert cycles(g) == [["sulcus_lab.compare.a", "sulcus_lab.pipeline.b"]]
    assert foreign_imports(g) == ["analysis.c -> sulcus_lab.compare.a (line 3)"]
    # compare (layer 5) importing pipeline (layer 6) is against the layers
    assert layer_violations(g) == [
        "sulcus_lab.compare.a -> sulcus_lab.pipeline.b (line 1): layer 6 >= 5"
    ]


def layers_mermaid() -> str:
    """The layer diagram of ``docs/architecture.md`` (made from :data:`LAYERS`)."""
    short = [" · ".join(p.removeprefix("sulcus_lab.") for p in la) for la in LAYERS]
    short[-1] = "sulcus_lab (the package) · __main__"
    rows = ["```mermaid", "flowchart TB"]
    for i in reversed(range(len(LAYERS))):
        below = f"L{i - 1}" if i else "base"
        rows.append(f'  L{i}["{short[i]}"] --> {below}')
    rows.append('  base["solver · optics · analysis (import nothing of each other)"]')
    return "\n".join([*rows, "```"]) + "\n"


def test_the_architecture_page_draws_the_layers():
    page = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    assert layers_mermaid() in page
