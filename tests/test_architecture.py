"""The package's layers import downwards only: no import loop among the modules of ``coahrs``, and no
module importing another module's private (underscore) name.

Read from the source with ``ast`` (every import statement, also those inside functions, since a
function-level import is still a dependency). A submodule importing from its own package's
``__init__`` (the package's public face) is not an edge of the graph. A compiled extension module
(``coahrs._core``, ``coahrs._core_f``: the binding) may be imported by name: its underscore says
"not for users", not "another module's internals".
"""

import ast
import importlib.machinery
import importlib.util
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "python" / "coahrs"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def is_extension(name: str) -> bool:
    try:
        spec = importlib.util.find_spec(name)
    except ModuleNotFoundError:  # the parent is a module, not a package: `name` is an attribute
        return False
    origin = getattr(spec, "origin", None) or ""
    return origin.endswith(tuple(importlib.machinery.EXTENSION_SUFFIXES))


def package_of(mod: str, path: Path) -> list:
    return mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]


def imports_of(mod: str):
    """``(target module, imported name or None, line)`` for every intra-package import of ``mod``."""
    path = MODULES[mod]
    pkg = package_of(mod, path)
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            base = (pkg[: len(pkg) - node.level + 1] + ([node.module] if node.module else []) if node.level
                    else (node.module or "").split("."))
            target = ".".join(base)
            if target.split(".")[0] != "coahrs":
                continue
            for a in node.names:
                yield target, a.name, node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "coahrs":
                    yield a.name, None, node.lineno


def module_aliases(mod: str) -> dict:
    """Local names bound to other package modules (``from . import io as cio``, ``import coahrs.io as x``)."""
    out = {}
    for target, name, _ in imports_of(mod):
        if name is not None and f"{target}.{name}" in MODULES:
            out[name] = f"{target}.{name}"
    path = MODULES[mod]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            for a in node.names:
                if a.asname and a.name in out:
                    out[a.asname] = out[a.name]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.asname and a.name in MODULES:
                    out[a.asname] = a.name
    return out


def graph() -> dict:
    edges = {m: set() for m in MODULES}
    for m in MODULES:
        for target, name, _ in imports_of(m):
            sub = f"{target}.{name}" if name else None
            t = sub if sub in MODULES else target
            # a submodule's import from its own package's face (its __init__) is not a dependency loop
            if t in MODULES and t != m and not m.startswith(t + "."):
                edges[m].add(t)
    return edges


def strongly_connected(edges: dict) -> list:
    """Tarjan's algorithm: the components of more than one module (the import loops)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(edges[v]):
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
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_the_package_has_modules():
    """The checks below read something: the package and its main modules are where they are looked for."""
    assert {"coahrs", "coahrs.observer", "coahrs.io", "coahrs.cli"} <= set(MODULES)


def test_no_import_loops():
    loops = strongly_connected(graph())
    assert not loops, "import loops (each a set of modules importing each other): " + "; ".join(
        " <-> ".join(c) for c in loops)


def test_no_module_imports_another_modules_private_name():
    found = []
    for m in MODULES:
        for target, name, line in imports_of(m):
            if name is None or not name.startswith("_") or name.startswith("__"):
                continue
            sub = f"{target}.{name}"
            if sub in MODULES:                      # a private *module*: its public names are fine to import
                continue
            if is_extension(sub):                   # the compiled binding
                continue
            if target != m:
                found.append(f"{MODULES[m].relative_to(PKG.parent)}:{line}: {m} imports {target}.{name}")
        aliases = module_aliases(m)
        for node in ast.walk(ast.parse(MODULES[m].read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith("_") and not node.attr.startswith("__")
                    and aliases[node.value.id] != m):
                found.append(f"{MODULES[m].relative_to(PKG.parent)}:{node.lineno}: {m} uses "
                             f"{aliases[node.value.id]}.{node.attr}")
    assert not found, "private names used across modules:\n" + "\n".join(sorted(set(found)))


@pytest.mark.parametrize("source, loops", [
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}, [["a", "b", "c"]]),
    ({"a": {"b"}, "b": set(), "c": {"b"}}, []),
    ({"a": {"b"}, "b": {"a"}, "c": {"d"}, "d": {"c"}}, [["a", "b"], ["c", "d"]]),
])
def test_loop_finder_finds_loops(source, loops):
    """The loop finder itself: it can fail (finds a planted loop, passes a tree)."""
    assert sorted(strongly_connected(source)) == loops
