"""The layers of docs/architecture.md hold: every import of every module, parsed from its source.

Three contracts, each parametrized so that a failure names the module (or package) at fault:

* an import goes to the module's own package or to a package of a lower layer (siblings in one
  layer do not import each other), read from the layer table of docs/architecture.md;
* the modules of one package import each other without a cycle. With the first rule this covers
  the whole package: a cycle through two packages needs an import that is not downwards;
* an import inside a function is explained by a ``# lazy:`` comment on its line or the line
  above, or by a module-level ``# lazy imports:`` comment;
* an import by name (``importlib.import_module``), which the parser cannot follow, is listed in
  ``BY_NAME`` with its target and reason; one that goes against the layers must name the version
  that removes it, and fails once the package reaches that version.

Imports inside functions count like those at the top: a deferred import is still a dependency.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGE = SRC / "sharedsteer"
DOC = ROOT / "docs" / "architecture.md"


@dataclass(frozen=True)
class Import:
    importer: str  # dotted module name
    target: str  # dotted module name (a module or a package)
    line: int
    in_function: bool


# Modules whose imports other work of issue 17 is changing, marked xfail(strict=True) in the module
# tests below: an entry must go as soon as its module passes (a strict xfail that passes fails).
# Not an exceptions list: every entry is work in progress with its owner, and the list ends empty.
PENDING: dict[str, str] = {}  # module -> why it is expected to fail (strict), while another change lands


@dataclass(frozen=True)
class ByName:
    target: str  # the module imported, or the prefix of the names built at run time ("pkg.")
    reason: str
    removed_in: tuple[int, int] | None = None  # required for an import against the layers


# Every importlib.import_module of the package. Not an exceptions list for the layers: the one
# upward entry is a deprecated alias, and test_an_upward_import_by_name_is_a_deprecation_that_ends
# fails from the version the CHANGELOG ("Deprecated") removes it in.
BY_NAME: dict[str, ByName] = {
    "sharedsteer.analysis.report": ByName(
        "sharedsteer.studies.report",
        "deprecated alias (PEP 562 module __getattr__) of the report that moved to studies/ in issue 17; "
        "it imports studies/ only when an old name is used; removed in 0.3 (CHANGELOG, Deprecated)",
        removed_in=(0, 3)),
    "sharedsteer.cli.main": ByName("sharedsteer.cli.", "registers the command modules of its own package"),
    "sharedsteer.studies.runner": ByName(
        "", "resolve_trial_function imports the trial function a study file names (user code, any module)"),
}


def _module_params(test: str) -> list:
    """Every module of the package, the PENDING ones marked xfail (strict) for ``test``."""
    failing = {"layers": set(), "lazy": set(PENDING)}[test]
    return [pytest.param(m, marks=pytest.mark.xfail(reason=PENDING[m], strict=True)) if m in failing else m
            for m in sorted(modules())]


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@cache
def modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_package(name: str) -> bool:
    return modules().get(name, Path()).name == "__init__.py"


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    if not _is_package(module):
        base = base[:-1]
    base = base[:len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _imports_of(module: str, path: Path) -> list[Import]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found: list[Import] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inside = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                found.extend(Import(module, a.name, child.lineno, in_function) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                base = _resolve(module, child)
                for a in child.names:
                    # ``from pkg import mod`` imports the module ``pkg.mod``; otherwise ``pkg``
                    sub = f"{base}.{a.name}"
                    found.append(Import(module, sub if sub in modules() else base, child.lineno, in_function))
            visit(child, inside)

    visit(tree, False)
    return found


@cache
def all_imports() -> tuple[Import, ...]:
    return tuple(i for m, p in modules().items() for i in _imports_of(m, p))


def unit_of(module: str) -> str:
    """The package (``sim``) or top-level module (``errors``, ``sharedsteer``) a module belongs to."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else parts[0]


@cache
def layer_table() -> dict[str, int]:
    """Unit -> layer number, from the table between the markers of docs/architecture.md."""
    text = DOC.read_text(encoding="utf-8")
    start, end = text.index("<!-- layer table"), text.index("<!-- end of layer table")
    table: dict[str, int] = {}
    for row in text[start:end].splitlines():
        m = re.match(r"\|\s*(\d+)\s*\|([^|]*)\|", row)
        if m:
            for unit in re.findall(r"`([A-Za-z_][A-Za-z0-9_]*)`", m.group(2)):
                assert unit not in table, f"{unit} is in two rows of the layer table of {DOC}"
                table[unit] = int(m.group(1))
    return table


def _package_ids() -> list[str]:
    return sorted({"core" if layer_table().get(unit_of(m)) == 0 else unit_of(m) for m in modules()})


def test_pending_modules_exist():
    # an entry for a module that moved or was renamed would mark nothing
    assert set(PENDING) <= set(modules())


def test_layer_table_is_read():
    # the table parses to the layers of DESIGN.md: models first, the CLI last, analysis below studies
    table = layer_table()
    assert table["errors"] == 0 and table["models"] == 1 and table["road"] == 2
    assert table["automation"] == table["driver"] < table["schemes"] < table["sim"] < table["studies"]
    assert table["analysis"] < table["studies"] < table["hil"] < table["cli"]


def test_the_checker_refuses_what_it_should(tmp_path):
    # the parser sees imports in functions, resolves relative imports and `from pkg import module`
    path = PACKAGE / "sim" / "plant.py"
    found = _imports_of("sharedsteer.sim.plant", path)
    assert any(i.target == "sharedsteer.automation.torque" and not i.in_function for i in found)
    fake = tmp_path / "fake.py"
    fake.write_text("def f():\n    from . import plant\n    from ..cli import main\n    import sharedsteer.sim\n")
    got = [(i.target, i.in_function) for i in _imports_of("sharedsteer.sim.fake", fake)]
    assert got == [("sharedsteer.sim.plant", True), ("sharedsteer.cli.main", True), ("sharedsteer.sim", True)]
    assert _layer_violations([Import("sharedsteer.sim.fake", "sharedsteer.cli.main", 3, True)])
    assert _layer_violations([Import("sharedsteer.automation.x", "sharedsteer.driver.synthetic", 1, False)])
    assert not _layer_violations([Import("sharedsteer.sim.x", "sharedsteer.automation.torque", 1, False)])
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_every_package_is_in_the_layer_table():
    missing = sorted({unit_of(m) for m in modules()} - set(layer_table()))
    assert not missing, (f"{', '.join(missing)} not in the layer table of docs/architecture.md; "
                         "add a row or put the module into a package of the table")


def _layer_violations(imports) -> list[str]:
    table = layer_table()
    bad = []
    for i in imports:
        if not i.target.startswith("sharedsteer"):
            continue
        a, b = unit_of(i.importer), unit_of(i.target)
        la, lb = table.get(a), table.get(b)
        if la is None or lb is None or a == b or (la == 0 and lb == 0):
            continue  # unknown units fail test_every_package_is_in_the_layer_table; the core is one unit
        if lb >= la:
            where = "the same layer" if lb == la else f"layer {lb}, above its own {la}"
            bad.append(f"line {i.line}: {i.importer} (layer {la}) imports {i.target} ({where})")
    return list(dict.fromkeys(bad))  # one line per import statement and target


@pytest.mark.parametrize("module", _module_params("layers"))
def test_imports_follow_the_layers(module):
    bad = _layer_violations(i for i in all_imports() if i.importer == module)
    assert not bad, "imports against the layers of docs/architecture.md:\n" + "\n".join(bad)


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a closed path, or None (iterative depth-first search)."""
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    for start in sorted(graph):
        if state.get(start):
            continue
        path, stack = [start], [iter(sorted(graph[start]))]
        state[start] = 1
        while stack:
            nxt = next(stack[-1], None)
            if nxt is None:
                state[path.pop()] = 2
                stack.pop()
            elif state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            elif not state.get(nxt):
                state[nxt] = 1
                path.append(nxt)
                stack.append(iter(sorted(graph.get(nxt, ()))))
    return None


@pytest.mark.parametrize("package", _package_ids())
def test_no_import_cycle_inside_a_package(package):
    def pkg(m: str) -> str:
        return "core" if layer_table().get(unit_of(m)) == 0 else unit_of(m)

    graph: dict[str, set[str]] = {m: set() for m in modules() if pkg(m) == package}
    for i in all_imports():
        if i.importer in graph and i.target in graph and i.target != i.importer:
            # a module's import of its own package's __init__ runs while that __init__ is loading
            if not i.importer.startswith(i.target + "."):
                graph[i.importer].add(i.target)
    cycle = _cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize("module", _module_params("lazy"))
def test_imports_inside_functions_say_why(module):
    lines = modules()[module].read_text(encoding="utf-8").splitlines()
    if any(line.startswith("# lazy imports:") for line in lines):
        return
    bad = []
    for i in all_imports():
        if i.importer != module or not i.in_function:
            continue
        k = i.line - 1
        # the comment may stand on the import's line or above a run of imports it belongs to
        while k > 0 and re.match(r"\s*(from\s|import\s)", lines[k - 1]) and "# lazy:" not in lines[k]:
            k -= 1
        if "# lazy:" not in lines[k] and not (k > 0 and lines[k - 1].strip().startswith("# lazy:")):
            bad.append(f"line {i.line}: import of {i.target} inside a function")
    assert not bad, ("imports inside functions without a `# lazy:` reason (docs/architecture.md); move them to "
                     "the top of the module:\n" + "\n".join(bad))


def _imports_by_name(module: str, path: Path) -> list[Import]:
    """The ``import_module(...)`` calls of a module, their target resolved where the source fixes it.

    A string literal or a module-level string constant is the target; an f-string gives its
    literal prefix; anything else gives ``""`` (decided at run time).
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    constants = {t.id: n.value.value for n in tree.body if isinstance(n, ast.Assign)
                 and isinstance(n.value, ast.Constant) and isinstance(n.value.value, str)
                 for t in n.targets if isinstance(t, ast.Name)}
    found = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and node.args):
            continue
        f = node.func
        name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
        if name not in ("import_module", "__import__"):
            continue
        arg = node.args[0]
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            target = arg.value
        elif isinstance(arg, ast.Name):
            target = constants.get(arg.id, "")
        elif isinstance(arg, ast.JoinedStr) and arg.values and isinstance(arg.values[0], ast.Constant):
            target = arg.values[0].value
        else:
            target = ""
        found.append(Import(module, target, node.lineno, True))
    return found


def _version() -> tuple[int, int]:
    text = (PACKAGE / "__init__.py").read_text(encoding="utf-8")
    major, minor = re.search(r'^__version__ = "(\d+)\.(\d+)', text, re.M).groups()
    return int(major), int(minor)


def test_every_import_by_name_is_listed_with_its_target():
    found = {(i.importer, i.target) for m, p in modules().items() for i in _imports_by_name(m, p)}
    assert found == {(m, b.target) for m, b in BY_NAME.items()}, (
        "importlib.import_module calls differ from BY_NAME in tests/test_layers.py: list a new one with its "
        "target and reason, or remove the entry of one that is gone")


def test_an_upward_import_by_name_is_a_deprecation_that_ends():
    # the checker sees the listed import as what it is: the shim of analysis (6) reaching studies (7)
    upward = {m: b for m, b in BY_NAME.items() if _layer_violations([Import(m, b.target, 0, True)])}
    assert set(upward) == {"sharedsteer.analysis.report"}
    for module, entry in upward.items():
        assert entry.removed_in is not None, f"{module} imports {entry.target} against the layers and never ends"
        assert _version() < entry.removed_in, (
            f"sharedsteer {'.'.join(map(str, _version()))}: remove {module} (deprecated, removed in "
            f"{'.'.join(map(str, entry.removed_in))}) and its BY_NAME entry")


def test_the_by_name_parser_reads_literals_constants_and_prefixes(tmp_path):
    fake = tmp_path / "fake.py"
    fake.write_text("import importlib\nNEW = 'sharedsteer.studies.x'\n"
                    "def f(n):\n    importlib.import_module(NEW)\n    importlib.import_module('a.b')\n"
                    "    importlib.import_module(f'sharedsteer.cli.{n}')\n    importlib.import_module(n)\n")
    got = [i.target for i in _imports_by_name("sharedsteer.analysis.fake", fake)]
    assert got == ["sharedsteer.studies.x", "a.b", "sharedsteer.cli.", ""]
    assert _layer_violations([Import("sharedsteer.analysis.fake", got[0], 0, True)])
