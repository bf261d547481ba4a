"""The shape of the package (README, architecture): no import circles between gsdit's modules (lazy,
function-local imports included), no file over 500 lines, the CLI is the roof (nothing imports it), and
the value types of gsdit.core sit below all behaviour."""

import ast
from pathlib import Path

from paths import REPO

PKG = REPO / "gsdit"
MAX_LINES = 500


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = p.relative_to(REPO).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


def _face_exports(path: Path) -> dict[str, str]:
    """{name: module it comes from} for the ``from gsdit.x import name`` lines of a package's __init__."""
    out = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").startswith("gsdit"):
            for a in node.names:
                out[a.asname or a.name] = f"{node.module}.{a.name}"
    return out


def _resolve(full: str, modules: dict[str, Path], depth: int = 0) -> str | None:
    """The module that ``full`` (a module, or a name in one) lives in; names re-exported by a package's
    __init__ are followed to the module that defines them."""
    if full in modules and modules[full].name != "__init__.py":
        return full
    if full in modules:  # a package itself: its face
        return full
    owner, _, name = full.rpartition(".")
    if owner in modules and modules[owner].name == "__init__.py" and depth < 8:
        src = _face_exports(modules[owner]).get(name)
        if src is not None:
            return _resolve(src, modules, depth + 1)
    while full and full not in modules:
        full = full.rpartition(".")[0]
    return full or None


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The gsdit modules ``name`` imports (names re-exported by package faces followed to their module)."""
    is_pkg = path.name == "__init__.py"
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = name.split(".")[: len(name.split(".")) - node.level + (1 if is_pkg else 0)]
                base = ".".join(anchor + ([node.module] if node.module else []))
            names = [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for full in names:
            if not full.startswith("gsdit"):
                continue
            target = _resolve(full, modules)
            if target and target != name:
                found.add(target)
    return found


def _graph():
    modules = _modules()
    return {m: _imports(m, p, modules) for m, p in modules.items()}


def _cycles(graph) -> list[list[str]]:
    """Strongly connected components with more than one module (iterative Tarjan)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def _is_package_face(module: str) -> bool:
    return (PKG.parent / module.replace(".", "/") / "__init__.py").exists()


def test_no_import_circles():
    # Names imported through a package's __init__ count as imports of the module that defines them; the
    # faces themselves are left out (importing one runs all its modules, which is no circle of design).
    graph = {
        m: {t for t in ts if not _is_package_face(t)} for m, ts in _graph().items() if not _is_package_face(m)
    }
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_file_over_500_lines():
    long = {
        str(p.relative_to(REPO)): n for p in PKG.rglob("*.py") if (n := p.read_text().count("\n")) > MAX_LINES
    }
    assert long == {}


def test_nothing_imports_the_cli():
    users = {
        m
        for m, ts in _graph().items()
        if not m.startswith("gsdit.cli") and any(t.startswith("gsdit.cli") for t in ts)
    }
    assert users == set()


def test_core_sits_below_behaviour():
    graph = _graph()
    for m, targets in graph.items():
        if m.startswith("gsdit.core"):
            assert targets <= {t for t in graph if t.startswith("gsdit.core")} | {"gsdit.errors"}, (
                m,
                targets,
            )
