"""The public API is documented in numpydoc (STYLE.md habit 5), checked from the source.

For every public function, method and class of the packages in ``DOCUMENTED`` (public: no leading
underscore, in the module's ``__all__`` where it has one, in a module whose name has no leading
underscore):

* a function or method with parameters has a ``Parameters`` section naming exactly those
  parameters; one that returns a value has ``Returns`` (``Yields`` for a generator); one whose
  body raises has ``Raises``;
* a class documents its constructor's parameters in ``Parameters`` (or ``Attributes`` for a
  dataclass); a dataclass field declared with :func:`sharedsteer.params.param` is documented by
  its unit and source there and need not be repeated, and private (``_name``) or ``init=False``
  fields are not parameters;
* module-level functions and classes have an ``Examples`` section (which ``test_doctests.py``
  runs); a method is exemplified by its class's example;
* the sections come in numpydoc's order (Parameters, Attributes, Returns, Yields, Raises,
  Examples).
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "sharedsteer"

# The packages (or modules) whose public API is fully documented; the check covers exactly these.
DOCUMENTED = ("models", "road", "automation", "analysis", "rackforce", "dyad", "scenarios.result",
              "schemes.registry")

_HEADER = re.compile(r"^[ \t]*([A-Z][A-Za-z ]+)\n[ \t]*-{3,}[ \t]*$", re.M)


def sections(doc: str) -> dict[str, str]:
    """``{section title: body}`` of a numpydoc docstring (``inspect.cleandoc``-ed)."""
    heads = list(_HEADER.finditer(doc))
    return {m.group(1).strip(): doc[m.end():heads[i + 1].start() if i + 1 < len(heads) else len(doc)]
            for i, m in enumerate(heads)}


def documented_names(body: str) -> set[str]:
    """The names a Parameters-like section documents: its entries at the least indentation."""
    lines = [line for line in body.splitlines() if line.strip()]
    if not lines:
        return set()
    indent = min(len(line) - len(line.lstrip()) for line in lines)
    names = set()
    for line in lines:
        if len(line) - len(line.lstrip()) == indent:
            head = line.split(" : ")[0].strip()
            names |= {n.strip().lstrip("*") for n in head.split(",") if n.strip()}
    return names


@dataclass
class Problem:
    where: str
    what: str

    def __str__(self):
        return f"{self.where}: {self.what}"


def _own_nodes(func: ast.AST):
    """Nodes of a function's body, not descending into nested functions, lambdas or classes."""
    stack = list(ast.iter_child_nodes(func))
    while stack:
        node = stack.pop()
        yield node
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            stack.extend(ast.iter_child_nodes(node))


def _decorator_names(node) -> set[str]:
    out = set()
    for d in node.decorator_list:
        d = d.func if isinstance(d, ast.Call) else d
        out.add(d.attr if isinstance(d, ast.Attribute) else getattr(d, "id", ""))
    return out


def _parameters(func, is_method: bool) -> list[str]:
    a = func.args
    names = [x.arg for x in a.posonlyargs + a.args]
    if is_method and names and "staticmethod" not in _decorator_names(func):
        names = names[1:]
    names += [x.arg for x in a.kwonlyargs]
    names += [x.arg for x in (a.vararg, a.kwarg) if x is not None]
    return names


def _check_function(func, where: str, is_method: bool) -> list[Problem]:
    doc = ast.get_docstring(func)
    if doc is None:
        return [Problem(where, "no docstring")]
    secs, problems = sections(doc), []
    params = _parameters(func, is_method)
    if params:
        if "Parameters" not in secs:
            problems.append(Problem(where, f"no Parameters section for {params}"))
        else:
            documented = documented_names(secs["Parameters"])
            if missing := [p for p in params if p not in documented]:
                problems.append(Problem(where, f"Parameters does not document {missing}"))
            if extra := sorted(documented - set(params)):
                problems.append(Problem(where, f"Parameters documents {extra}, which the signature lacks"))
    own = list(_own_nodes(func))
    generator = any(isinstance(n, (ast.Yield, ast.YieldFrom)) for n in own)
    returns = any(isinstance(n, ast.Return) and n.value is not None
                  and not (isinstance(n.value, ast.Constant) and n.value.value is None) for n in own)
    if generator and "Yields" not in secs:
        problems.append(Problem(where, "a generator without a Yields section"))
    if returns and not generator and "Returns" not in secs:
        problems.append(Problem(where, "returns a value but has no Returns section"))
    if any(isinstance(n, ast.Raise) and n.exc is not None for n in own) and "Raises" not in secs:
        problems.append(Problem(where, "raises but has no Raises section"))
    if not is_method and "Examples" not in secs:
        problems.append(Problem(where, "no Examples section"))
    return problems + _check_order(secs, where)


_ORDER = ("Parameters", "Attributes", "Returns", "Yields", "Raises", "Examples")


def _check_order(secs: dict[str, str], where: str) -> list[Problem]:
    """numpydoc's order of the sections checked here (dicts keep the docstring's order)."""
    present = [t for t in secs if t in _ORDER]
    if present != sorted(present, key=_ORDER.index):
        return [Problem(where, f"sections out of numpydoc order: {present}")]
    return []


def _check_class(cls, where: str) -> list[Problem]:
    doc = ast.get_docstring(cls)
    problems = []
    if doc is None:
        return [Problem(where, "no docstring")]
    secs = sections(doc)
    if "Examples" not in secs:
        problems.append(Problem(where, "no Examples section"))
    problems += _check_order(secs, where)
    documented = set()
    for title in ("Parameters", "Attributes"):
        documented |= documented_names(secs.get(title, ""))
    if "dataclass" in _decorator_names(cls) or any(getattr(b, "id", "") == "NamedTuple" for b in cls.bases):
        needed = [n.target.id for n in cls.body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
                  and not n.target.id.startswith("_") and "ClassVar" not in ast.unparse(n.annotation)
                  and not (isinstance(n.value, ast.Call) and getattr(n.value.func, "id", "") == "param")
                  and not (isinstance(n.value, ast.Call) and any(k.arg == "init" and getattr(k.value, "value", 1) is False
                                                                 for k in n.value.keywords))]
    else:
        init = next((n for n in cls.body if isinstance(n, ast.FunctionDef) and n.name == "__init__"), None)
        needed = _parameters(init, is_method=True) if init is not None else []
        if init is not None and ast.get_docstring(init):
            documented |= documented_names(sections(ast.get_docstring(init)).get("Parameters", ""))
    if missing := [n for n in needed if n not in documented]:
        problems.append(Problem(where, f"constructor parameters not documented: {missing}"))
    for node in cls.body:
        if (isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_")
                and not _decorator_names(node) & {"property", "overload", "setter"}):
            problems += _check_function(node, f"{where}.{node.name}", is_method=True)
    return problems


def check_module(path: Path, root: Path = PACKAGE.parent) -> list[Problem]:
    """Every problem of the public docstrings of one module (``root``: the folder of the package)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    public = None
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "__all__" for t in node.targets):
            public = set(ast.literal_eval(node.value))
    module = ".".join(path.relative_to(root).with_suffix("").parts)
    problems = []
    for node in tree.body:
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            continue
        if node.name.startswith("_") or (public is not None and node.name not in public):
            continue
        if "overload" in _decorator_names(node):
            continue
        where = f"{module}.{node.name}"
        problems += _check_class(node, where) if isinstance(node, ast.ClassDef) else \
            _check_function(node, where, is_method=False)
    return problems


def public_modules(name: str) -> list[Path]:
    """The public modules of a package (``"road"``) or the one module named (``"analysis.metrics"``)."""
    path = PACKAGE.joinpath(*name.split("."))
    files = sorted(path.rglob("*.py")) if path.is_dir() else [path.with_suffix(".py")]
    assert files and files[0].exists(), f"{name} is neither a package nor a module of sharedsteer"
    return [p for p in files
            if not any(part.startswith("_") and part != "__init__.py" for part in p.relative_to(PACKAGE).parts)]


@pytest.mark.parametrize("name", DOCUMENTED)
def test_every_public_name_is_documented_in_numpydoc(name):
    problems = [str(p) for path in public_modules(name) for p in check_module(path)]
    assert problems == [], "\n".join(problems)


def test_the_check_finds_each_kind_of_gap(tmp_path):
    bad = '''
__all__ = ["f", "g", "h", "C"]

def f(a, *, b=1):
    """Sum.

    Parameters
    ----------
    a : float
        A (m).
    c : float
        Gone.
    """
    if a < 0:
        raise ValueError("a")
    return a + b

def g():
    """Nothing to document but the example.

    Examples
    --------
    >>> g()
    """

def hidden(x):
    pass

def h():
    """Sections in the wrong order.

    Examples
    --------
    >>> h()
    2

    Returns
    -------
    int
        Two.
    """
    return 2

class C:
    """A class.

    Examples
    --------
    >>> C(1).value()
    1
    """

    def __init__(self, x):
        self.x = x

    def value(self):
        """The x."""
        return self.x
'''
    path = tmp_path / "probe.py"
    path.write_text(bad)
    problems = [p.what for p in check_module(path, tmp_path)]
    assert "Parameters does not document ['b']" in problems
    assert "Parameters documents ['c'], which the signature lacks" in problems
    assert "returns a value but has no Returns section" in problems
    assert "raises but has no Raises section" in problems
    assert "no Examples section" in problems
    assert "constructor parameters not documented: ['x']" in problems
    assert "sections out of numpydoc order: ['Examples', 'Returns']" in problems
    assert len(problems) == 8  # and C.value's missing Returns; g and the private `hidden` pass

