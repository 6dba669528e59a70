"""The project's own promises: the README's test command is what CI runs."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_commands() -> list[str]:
    lines = (ROOT / "README.md").read_text().splitlines()
    blocks, inside = [], False
    for line in lines:
        if line.startswith("```"):
            inside = not inside
            continue
        if inside and line.strip() and not line.lstrip().startswith("#"):
            blocks.append(line.strip())
    return blocks


def test_ci_runs_exactly_the_readme_test_command():
    main_job, tests = _readme_commands()[:2]
    assert "swarmtrack" in main_job and "pytest" in tests
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    assert tests in ci


def _import_graph() -> dict[str, set[str]]:
    """module -> the package modules it imports at its top level (imports inside functions are lazy)."""
    import ast

    root = Path(__file__).resolve().parents[1] / "src"
    graph: dict[str, set[str]] = {}
    for path in sorted((root / "swarmtrack").rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        module = ".".join(parts[:-1] if is_package else parts)
        package = module.split(".") if is_package else module.split(".")[:-1]
        edges = graph.setdefault(module, set())
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package[: len(package) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                names = [f"{target}.{a.name}" for a in node.names]
                submodules = [n for n in names if (root / n.replace(".", "/")).with_suffix(".py").exists()
                              or (root / n.replace(".", "/") / "__init__.py").exists()]
                edges.update(submodules)
                if node.module or len(submodules) < len(names):  # `from . import sub` reads no package name
                    edges.add(target)
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("swarmtrack"):
                edges.add(node.module)
        edges.discard(module)
    return graph


def test_the_package_imports_have_no_cycle():
    graph = _import_graph()
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if nxt not in graph:
                continue
            # a package's __init__ importing its own submodules is how packages are built, not a cycle
            if state.get(nxt) == 1 and not node.startswith(nxt + "."):
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])


# The only imports kept inside functions, each keeping a dependency out of code that does not need it
# (docs/index.md, "Imports"): module -> the modules it may import lazily.
LAZY_IMPORTS = {
    "swarmtrack.cli": {".env.render"},  # matplotlib, only to draw
    "swarmtrack.eval.figures": {"matplotlib.figure"},
    "swarmtrack.env.pettingzoo_env": {".render", "matplotlib.pyplot"},
    "swarmtrack.bench": {"mpe2", "vmas", "threadpoolctl"},  # optional peers
    "swarmtrack.experiments.backends": {"ray"},  # optional extra
    "swarmtrack.train.logger": {"torch.utils.tensorboard"},  # only when a run logs to TensorBoard
    "swarmtrack.train.loop": {"fcntl"},  # POSIX only
    # a worker loads torch only after setting its thread counts
    "swarmtrack.experiments.grid": {"torch", "..algos", "..train", "..train.loop", "..train.checkpoint"},
}


def test_imports_are_at_module_top_except_the_listed_lazy_ones():
    import ast

    root = ROOT / "src"
    found: dict[str, set[str]] = {}
    for path in sorted((root / "swarmtrack").rglob("*.py")):
        module = ".".join(path.relative_to(root).with_suffix("").parts).removesuffix(".__init__")
        for func in ast.walk(ast.parse(path.read_text())):
            if not isinstance(func, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(func):
                if isinstance(node, ast.Import):
                    found.setdefault(module, set()).update(a.name for a in node.names)
                elif isinstance(node, ast.ImportFrom):
                    found.setdefault(module, set()).add("." * node.level + (node.module or ""))
    unexpected = {m: sorted(names - LAZY_IMPORTS.get(m, set())) for m, names in found.items()
                  if names - LAZY_IMPORTS.get(m, set())}
    assert not unexpected, f"imports inside functions (move them to the module's top): {unexpected}"
