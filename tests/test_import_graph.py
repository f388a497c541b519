"""v2f_cli's joins, read from the source with ``ast``: its import graph has no circle,
and no module outside ``v2f_cli/envs/`` tests an engine's type.

Imports inside functions count: they hide a circle from Python's import machinery
(the second module is imported only when the function runs) but not from a reader.
An edge goes to the module a statement names: ``from v2f_cli.envs import pixels``
is an edge to ``v2f_cli.envs.pixels``, ``from v2f_cli.envs.vector import x`` one to
``v2f_cli.envs.vector``; a package's ``__init__`` is the module of the package's name.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "v2f_cli"
ENVS = f"{PACKAGE}.envs"
#: The built-ins that test a value's type.
TYPE_TESTS = {"isinstance", "issubclass"}

Graph = dict[str, set[str]]


# ---------------------------------------------------------------- reading the source


def modules_of(root: Path, package: str) -> dict[str, Path]:
    """Every module of ``package`` under ``root``, by dotted name."""
    out = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _from_base(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    """The module a ``from ... import`` statement reads from, relative levels resolved."""
    if node.level == 0:
        return node.module or ""
    parts = module.split(".") if is_package else module.split(".")[:-1]
    parts = parts[: len(parts) - (node.level - 1)]
    return ".".join([*parts, node.module] if node.module else parts)


def bindings(module: str, path: Path) -> Iterator[tuple[str, str, str | None]]:
    """(local name, module, attribute or None) for each name an import statement binds,
    anywhere in the module (functions included)."""
    is_package = path.name == "__init__.py"
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname:
                    yield alias.asname, alias.name, None
                else:  # ``import a.b`` binds ``a``, and imports a.b
                    yield alias.name.split(".")[0], alias.name, None
        elif isinstance(node, ast.ImportFrom):
            base = _from_base(module, is_package, node)
            for alias in node.names:
                yield alias.asname or alias.name, base, alias.name


def import_graph(root: Path, package: str) -> Graph:
    """Each module of ``package`` and the modules of ``package`` it imports."""
    modules = modules_of(root, package)
    graph: Graph = {name: set() for name in modules}
    for name, path in modules.items():
        for _, base, attr in bindings(name, path):
            submodule = f"{base}.{attr}" if attr else None
            target = submodule if submodule in modules else base
            if target in modules and target != name:
                graph[name].add(target)
    return graph


def find_cycles(graph: Graph) -> list[list[str]]:
    """One cycle per back edge of a depth-first walk (first module repeated last); none
    exactly when the graph has no cycle."""
    cycles: list[list[str]] = []
    done: set[str] = set()
    path: list[str] = []

    def visit(node: str) -> None:
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt in path:
                cycles.append([*path[path.index(nxt) :], nxt])
            elif nxt not in done:
                visit(nxt)
        path.pop()
        done.add(node)

    for node in sorted(graph):
        if node not in done:
            visit(node)
    return cycles


def in_envs(module: str, package: str) -> bool:
    return module == f"{package}.envs" or module.startswith(f"{package}.envs.")


def engine_classes(root: Path, package: str) -> set[tuple[str, str]]:
    """(module, class) of each stepping engine under ``package.envs``: a class that
    defines ``step``, or inherits from one that does."""
    classes: dict[tuple[str, str], ast.ClassDef] = {}
    for name, path in modules_of(root, package).items():
        if in_envs(name, package):
            for node in ast.parse(path.read_text()).body:
                if isinstance(node, ast.ClassDef):
                    classes[(name, node.name)] = node

    def steps(key: tuple[str, str]) -> bool:
        node = classes[key]
        if any(isinstance(f, ast.FunctionDef) and f.name == "step" for f in node.body):
            return True
        parents = [(key[0], b.id) for b in node.bases if isinstance(b, ast.Name)]
        return any(p in classes and steps(p) for p in parents)

    return {key for key in classes if steps(key)}


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value)
        return None if head is None else f"{head}.{node.attr}"
    return None


def type_tests(module: str, path: Path, engines: set[tuple[str, str]]) -> list[str]:
    """Each ``isinstance``/``issubclass`` call in the module whose class is an engine
    class, as ``file:line: source``."""
    local = {name: (base, attr) for name, base, attr in bindings(module, path)}

    def engine(expr: ast.expr) -> bool:
        if isinstance(expr, ast.Tuple):
            return any(engine(e) for e in expr.elts)
        dotted = _dotted(expr)
        if dotted is None:
            return False
        head, _, rest = dotted.partition(".")
        if head not in local:
            return False
        base, attr = local[head]
        if attr is None and base.startswith(f"{head}."):  # ``import a.b`` bound ``a``
            full = dotted
        else:
            full = ".".join(p for p in (base, attr, rest) if p)
        owner, _, cls = full.rpartition(".")
        return (owner, cls) in engines

    source = path.read_text()
    found: list[tuple[int, str | None]] = []
    for node in ast.walk(ast.parse(source)):
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in TYPE_TESTS
            and len(node.args) == 2
            and engine(node.args[1])
        ):
            found.append((node.lineno, ast.get_source_segment(source, node)))
    return [f"{path}:{line}: {text}" for line, text in sorted(found)]


# ---------------------------------------------------------------- v2f_cli itself


def test_v2f_cli_imports_form_no_circle():
    graph = import_graph(ROOT, PACKAGE)
    assert len(graph) > 50 and graph[f"{PACKAGE}.learn.trainer"]  # the source was read
    cycles = find_cycles(graph)
    assert not cycles, "import circles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_no_module_outside_envs_tests_an_engine_type():
    engines = engine_classes(ROOT, PACKAGE)
    # The engines are found: a class renamed or moved must not empty the check.
    assert {
        (f"{ENVS}.vector", "VectorRewardEnv"),
        (f"{ENVS}.vector", "PixelVectorEnv"),
        (f"{ENVS}.pooled", "EnvPoolVectorEnv"),
        (f"{ENVS}.pooled", "PipelinedEnvPool"),
    } <= engines
    found = [
        hit
        for name, path in modules_of(ROOT, PACKAGE).items()
        if not in_envs(name, PACKAGE)
        for hit in type_tests(name, path, engines)
    ]
    assert not found, "engine types tested outside v2f_cli/envs:\n" + "\n".join(found)


# ---------------------------------------------------------------- the checks can fail


def test_the_cycle_finder_finds_a_hand_made_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert find_cycles(graph) == [["a", "b", "c", "a"]]
    graph["c"] = set()
    assert find_cycles(graph) == []
    assert find_cycles({"a": {"b"}, "b": {"a", "c"}, "c": {"b"}}) == [
        ["a", "b", "a"],
        ["b", "c", "b"],
    ]


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_a_circle_hidden_in_a_function_and_relative_imports_is_found(tmp_path):
    _write(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/sub/__init__.py": "",
            "pkg/sub/low.py": "def f():\n    from pkg.top import g\n    return g\n",
            "pkg/sub/mid.py": "from . import low\nfrom .low import f\n",
            "pkg/top.py": "from .sub.mid import f\nimport os\n",
            "pkg/other.py": "from pkg.sub import mid as m\n",
        },
    )
    graph = import_graph(tmp_path, "pkg")
    assert graph["pkg.sub.mid"] == {"pkg.sub.low"}
    assert graph["pkg.other"] == {"pkg.sub.mid"}
    assert graph["pkg.top"] == {"pkg.sub.mid"}  # os is not the package's
    (cycle,) = find_cycles(graph)
    assert len(cycle) == 4 and cycle[0] == cycle[-1]
    assert set(cycle) == {"pkg.sub.low", "pkg.sub.mid", "pkg.top"}


def test_an_engine_type_test_is_found_however_it_is_named(tmp_path):
    _write(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/envs/__init__.py": "",
            "pkg/envs/pooled.py": (
                "class Pool:\n    def step(self, a):\n        return a\n"
                "class Piped(Pool):\n    pass\n"
                "class Arrivals:\n    pass\n"
            ),
            "pkg/envs/inside.py": "from pkg.envs.pooled import Pool\nisinstance(1, Pool)\n",
            "pkg/learn.py": (
                "from pkg.envs.pooled import Arrivals, Piped as P\n"
                "from pkg.envs import pooled\n"
                "def f(env):\n"
                "    import pkg.envs.pooled\n"
                "    isinstance(env, Arrivals)\n"  # not an engine
                "    isinstance(env, P)\n"
                "    isinstance(env, (int, pooled.Pool))\n"
                "    issubclass(type(env), pkg.envs.pooled.Piped)\n"
            ),
        },
    )
    engines = engine_classes(tmp_path, "pkg")
    assert engines == {("pkg.envs.pooled", "Pool"), ("pkg.envs.pooled", "Piped")}
    hits = type_tests("pkg.learn", tmp_path / "pkg/learn.py", engines)
    assert [hit.split(":")[1] for hit in hits] == ["6", "7", "8"]
