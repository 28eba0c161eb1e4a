"""The packages' import graph: one-way (no cycle), and no function-level import of a project
module except the few listed in ``ALLOWED_LAZY`` with their reason.

Every module of :data:`PACKAGES` is parsed with :mod:`ast` (imports at module level, in
classes and inside functions); ``from pkg import name`` counts as an import of ``pkg.name``
when that is a module, else of ``pkg``. A function-level import of a third-party module (a
heavy optional dependency: Ray, POT, cvxpy, stable-baselines3, Minari, matplotlib, tqdm, or
torch in modules that must load without it) is allowed but needs a comment, on its line or
the line above, that says why it is lazy.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Packages whose modules form the checked graph.
PACKAGES = ("wail_ref", "continuous", "benchmarks", "studies", "report")

#: (importing module, imported module, reason): the only function-level imports of project
#: modules. None of them breaks a cycle: the graph has no cycle with them counted.
ALLOWED_LAZY = (
    ("continuous", "continuous.learners",
     "PEP 562 attribute continuous.WAIL / GAIL / BC: `import continuous.config` and "
     "`import continuous.envs` stay torch-free"),
    ("wail_ref.algorithms.wail", "wail_ref.regularized",
     "wail_ref.regularized needs torch; `import wail_ref` does not"),
)


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            rel = p.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out[".".join(parts)] = p
    return out


def _resolve(name: str, mods: dict) -> str | None:
    """The project module ``name`` is, or lies in (None: not a project module)."""
    while name:
        if name in mods:
            return name
        name = name.rpartition(".")[0]
    return None


def _imports(mod: str, path: Path, mods: dict):
    """(imported module, line, at module level, node) of each project import of ``mod``;
    third-party function-level imports as (None, line, False, node)."""
    tree = ast.parse(path.read_text(), str(path))
    is_pkg = path.name == "__init__.py"

    def visit(node, top: bool):
        for child in ast.iter_child_nodes(node):
            inner = top and not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef,
                                                   ast.Lambda))
            if isinstance(child, ast.Import):
                for a in child.names:
                    yield _resolve(a.name, mods), child.lineno, top, child
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = mod if is_pkg else mod.rpartition(".")[0]
                    for _ in range(child.level - 1):
                        base = base.rpartition(".")[0]
                    src = f"{base}.{child.module}" if child.module else base
                else:
                    src = child.module or ""
                if src == "__future__":
                    continue
                targets = [_resolve(f"{src}.{a.name}", mods) for a in child.names]
                for t in targets or [None]:
                    yield t if t is not None else _resolve(src, mods), child.lineno, top, child
            else:
                yield from visit(child, inner)

    yield from visit(tree, True)


def _graph():
    mods = _modules()
    edges: dict[str, set[str]] = {m: set() for m in mods}
    lazy = []
    for m, p in mods.items():
        for target, line, top, node in _imports(m, p, mods):
            if target is not None and target != m:
                edges[m].add(target)
            if not top:
                lazy.append((m, target, line, node, p))
    return mods, edges, lazy


def _find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    colour = dict.fromkeys(edges, 0)
    stack: list[str] = []

    def dfs(u):
        colour[u] = 1
        stack.append(u)
        for v in sorted(edges[u]):
            if colour[v] == 1:
                return [*stack[stack.index(v):], v]
            if colour[v] == 0 and (c := dfs(v)):
                return c
        stack.pop()
        colour[u] = 2
        return None

    for u in sorted(edges):
        if colour[u] == 0 and (c := dfs(u)):
            return c
    return None


def test_no_import_cycle():
    _, edges, _ = _graph()
    cycle = _find_cycle(edges)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_package_init_imports_of_submodules_are_edges():
    """The graph sees ``from pkg import module`` (and the ``__init__`` -> submodule edges)."""
    _, edges, _ = _graph()
    assert "continuous.config" in edges["continuous.train"]
    assert "continuous._io" in edges["continuous.config"]
    assert "wail_ref.mdp" in edges["wail_ref"]


def test_no_function_level_import_of_a_project_module_unless_listed():
    _, _, lazy = _graph()
    allowed = {(a, b) for a, b, _ in ALLOWED_LAZY}
    found = {(m, t) for m, t, *_ in lazy if t is not None}
    bad = sorted(f"{p.relative_to(ROOT)}:{line}: {m} imports {t} inside a function"
                 for m, t, line, _, p in lazy if t is not None and (m, t) not in allowed)
    assert not bad, "\n".join(bad)
    stale = sorted(allowed - found)
    assert not stale, f"ALLOWED_LAZY entries that no longer occur: {stale}"


def test_lazy_third_party_imports_say_why():
    """A function-level import of a third-party module has a comment saying why it is not at
    the top: on its line, or on a line of its group of imports (the import lines above it,
    with blank lines and a ``matplotlib.use(...)`` backend choice between them), or on the line
    just above the group."""
    _, _, lazy = _graph()
    bad = []
    for m, t, line, node, p in lazy:
        if t is not None:
            continue
        lines = p.read_text().splitlines()
        group, k = [lines[line - 1]], line - 2
        while k >= 0 and (not lines[k].strip()
                          or lines[k].strip().startswith(("import ", "from ", "matplotlib.use("))):
            group.append(lines[k])
            k -= 1
        if k >= 0 and lines[k].strip().startswith("#"):
            group.append(lines[k])
        if not any("#" in g for g in group):
            bad.append(f"{p.relative_to(ROOT)}:{line}: {lines[line - 1].strip()}")
    assert not bad, "lazy imports without a comment saying why:\n" + "\n".join(bad)


def test_config_imports_no_torch():
    """``continuous.config`` (TrainConfig, the task defaults) loads without torch, in a fresh
    interpreter (the results pages read run configs through it)."""
    code = ("import sys; import continuous.config; "
            "bad = [m for m in ('torch',) if m in sys.modules]; "
            "assert not bad, bad")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
