"""crowdnav's imports: no circle, and at the top of each file.

The import graph is built with ``ast`` from every ``import`` in the package,
those inside functions included (a circle hidden in a function is still a
circle).  Inside a function only heavy optional dependencies may be imported,
so that a reader sees a module's dependencies at its top.
"""

import ast
from pathlib import Path

import crowdnav

ROOT = Path(crowdnav.__file__).parent

HEAVY = {"torch", "stable_baselines3", "gymnasium", "distributed", "dask", "papermill",
         "nbformat", "nbconvert", "nbclient", "jupyter_book", "sphinx", "PIL", "matplotlib",
         "sklearn", "cloudpickle", "fcntl", "importlib", "IPython", "hypothesis", "numba"}
"""Top-level packages a function may import: heavy (seconds to import), optional
(not every run needs them), platform-dependent (``fcntl``), or the machinery of
importing an extension by name (``importlib``)."""

NOT_YET_AT_THE_TOP = {"predictors/precomputed.py", "reproduce.py"}
"""Files that still import light modules inside functions (to be emptied)."""


def _modules():
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT)
        parts = ["crowdnav", *rel.with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        yield ".".join(parts), path, rel.as_posix()


def _imports(tree, module: str, is_package: bool):
    """``(name, inside_function)`` for every import in ``tree``."""
    package = module if is_package else module.rpartition(".")[0]

    def visit(node, inside):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and ast.unparse(child.test) == "TYPE_CHECKING":
                continue  # annotations only: never imported when the code runs
            here = inside or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, ast.Import):
                for alias in child.names:
                    yield alias.name, inside
            elif isinstance(child, ast.ImportFrom):
                base = child.module or ""
                if child.level:
                    up = package.split(".")[: len(package.split(".")) - child.level + 1]
                    base = ".".join(up + ([base] if base else []))
                yield base, inside
                for alias in child.names:  # "from crowdnav import ladder" imports a module
                    yield f"{base}.{alias.name}", inside
            yield from visit(child, here)

    yield from visit(tree, False)


def _graph():
    modules = {name: (path, rel) for name, path, rel in _modules()}
    edges, inner = {name: set() for name in modules}, []
    for name, (path, rel) in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for target, inside in _imports(tree, name, path.name == "__init__.py"):
            if inside:
                inner.append((rel, target))
            if target in modules and target != name:
                edges[name].add(target)
    return edges, inner


def _cycle(edges):
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(edges[node]):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = "done"
        return None

    for node in sorted(edges):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def _without_packages(edges):
    """A package's ``__init__`` re-exports its submodules; an import of a
    submodule through it is an edge to the submodule, not a circle through
    the package itself."""
    packages = {name for name in edges if any(other.startswith(name + ".") for other in edges)}
    return {name: {t for t in targets if t not in packages or not name.startswith(t + ".")}
            for name, targets in edges.items()}


def test_the_import_graph_has_no_circle():
    edges, _ = _graph()
    cycle = _cycle(_without_packages(edges))
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_the_cycle_finder_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


HEAVY_AT_THE_TOP = {"torch", "stable_baselines3", "gymnasium", "numba"}
"""A crowdnav module that imports one of these at its top (itself, or through
another crowdnav module that does) is heavy too: importing it costs seconds."""


def _heavy_modules() -> set:
    modules = {name: path for name, path, _ in _modules()}
    top = {name: {t for t, inside in _imports(ast.parse(path.read_text(encoding="utf-8")),
                                               name, path.name == "__init__.py") if not inside}
           for name, path in modules.items()}
    heavy = {name for name, targets in top.items()
             if any(t.split(".")[0] in HEAVY_AT_THE_TOP for t in targets)}
    while True:
        more = {name for name, targets in top.items() if targets & heavy} - heavy
        if not more:
            return heavy
        heavy |= more


def _light(target: str, heavy: set) -> bool:
    """Whether ``target`` (a module, or a name ``from`` one) is light to import."""
    return (target.split(".")[0] not in HEAVY and target not in heavy
            and target.rpartition(".")[0] not in heavy)


def test_functions_import_only_heavy_optional_dependencies():
    _, inner = _graph()
    heavy = _heavy_modules()
    light = sorted({(rel, target) for rel, target in inner
                    if _light(target, heavy) and rel not in NOT_YET_AT_THE_TOP})
    assert not light, f"imports inside functions (move them to the top): {light}"


def test_the_known_list_names_only_files_that_still_need_it():
    _, inner = _graph()
    heavy = _heavy_modules()
    still = {rel for rel, target in inner if _light(target, heavy)}
    assert not NOT_YET_AT_THE_TOP - still, "clean now: remove from NOT_YET_AT_THE_TOP"
