"""The package's shape: one subpackage per layer, imports between subpackages
pointing only down, everything outside a subpackage using the names its
`__init__` exports, private modules named with `_`, no cycle between modules,
no module above 400 lines and no function above 80, and no subpackage that
pulls Open3D, scikit-learn or Matplotlib in when imported. Read from the
source with `ast` (the last rule imports each subpackage in a fresh process).

Run `python tests/test_layers.py` for the whole list of what breaks a rule.
"""
from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "workbook"

# The subpackages, lowest first (docs/layout.md draws them). A subpackage may
# import from the ones before it, never from one after it.
LAYER_PLAN = ["base", "geometry", "world", "sim", "view", "perception", "learning", "recognition",
              "manipulation", "jobs", "exercises", "grading", "cli"]
# Modules of the package itself, outside every subpackage, and what each may import.
TOP_MODULES = {"__init__": "the version, quick() and the one error type, from base",
               "__main__": "`python -m workbook`, which is the command line",
               "_lazy": "the lazy-name table every subpackage's __init__ uses, and Open3D loaded on first use",
               "_moved": "the old module paths, for one release"}
# Public modules inside a subpackage (every other module's name starts with `_`).
PUBLIC_MODULES = {"exercises.solutions": "the file an instructor leaves out of the copy handed to learners",
                  "grading.__main__": "`python -m workbook.grading`"}

MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80
# Third-party packages that always go at the top of a module (never lazy).
TOP_ONLY = {"numpy", "scipy", "sklearn", "pybullet", "open3d"}
SELF_CONTAINED = {  # modules whose functions import what they use in their own body
    "exercises.solutions": "each function's source becomes a notebook's solution cell, imports and all",
}
OPTIONAL_IMPORTS = {  # (module, workbook module it imports inside a function, guarded by ImportError)
    ("exercises._core", "exercises.solutions"): "a copy of the workbook handed out to learners has no solutions",
}
LATE_IMPORTS = {  # (module, workbook module it imports inside a function, at the point it is needed)
    ("cli._main", "cli._dispatch"): "--help and usage errors answer before Open3D, scikit-learn and Matplotlib load",
}
# Heavy libraries that importing a subpackage alone must not load.
HEAVY = ("open3d", "sklearn", "matplotlib", "meshcat", "trimesh", "dask", "skops")


def module_name(path: Path, package: Path) -> str:
    parts = list(path.relative_to(package).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts.pop()
    return ".".join(parts)


def modules(package: Path) -> dict:
    """name -> path of every module of the package."""
    return {module_name(p, package): p for p in sorted(package.rglob("*.py")) if ".ipynb_checkpoints" not in p.parts}


def subpackage_of(name: str):
    """The subpackage a module belongs to (None for the package's own top modules)."""
    first = name.split(".")[0]
    return first if (first in LAYER_PLAN or "." in name) else None


def exports(package: Path) -> dict:
    """subpackage -> {public name: private module} from its __init__'s `attach` table."""
    out = {}
    for init in sorted(package.glob("*/__init__.py")):
        tree = ast.parse(init.read_text())
        table = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "attach":
                for key, value in zip(node.args[1].keys, node.args[1].values):
                    for name in ast.literal_eval(value):
                        table[name] = ast.literal_eval(key)
        out[init.parent.name] = table
    return out


def _defined(tree) -> set:
    out = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, ast.Assign):
            out |= {n.id for t in node.targets for n in ast.walk(t) if isinstance(n, ast.Name)}
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.add(node.target.id)
    return out


def _resolve(node: ast.ImportFrom, name: str, path: Path, known: dict) -> list:
    """[(target module, imported name or None)] of one workbook `from` import; [] for any other."""
    if node.level == 0:
        if (node.module or "").split(".")[0] != "workbook":
            return []
        base = (node.module or "").split(".")[1:]
    else:
        start = [] if name == "__init__" else name.split(".")
        if path.name != "__init__.py":
            start = start[:-1]
        base = (start[:len(start) - (node.level - 1)] if node.level > 1 else start) + \
            (node.module.split(".") if node.module else [])
    module = ".".join(base) or "__init__"
    out = []
    for alias in node.names:
        sub = ".".join(base + [alias.name])
        out.append((sub, None) if sub in known else (module, alias.name))
    return out


class _Imports(ast.NodeVisitor):
    """Every import of one module, with whether it is inside a function or class."""

    def __init__(self):
        self.found, self.depth = [], 0

    def _nested(self, node):
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_ClassDef = visit_Lambda = _nested

    def visit_Import(self, node):
        self.found.append((node, self.depth > 0))

    def visit_ImportFrom(self, node):
        self.found.append((node, self.depth > 0))


def _top_package(node) -> list:
    if isinstance(node, ast.Import):
        return [a.name.split(".")[0] for a in node.names]
    return [] if node.level else [(node.module or "").split(".")[0]]


def _targets(node, name, path, known) -> list:
    if isinstance(node, ast.ImportFrom):
        return _resolve(node, name, path, known)
    return [(a.name[len("workbook."):] or "__init__", None) for a in node.names
            if a.name == "workbook" or a.name.startswith("workbook.")]


def _crossing(at: str, target: str, imported, own, known: dict, table: dict):
    """What is wrong with one import of `target` (and `imported` from it) from outside its subpackage, or None."""
    sub = subpackage_of(target)
    if sub is None or sub == own:
        return None
    if target == sub and imported is None:
        return None                                        # the subpackage itself
    if target in PUBLIC_MODULES:
        return None
    if target != sub:
        return f"{at}: imports workbook.{target}, a private module of workbook.{sub}; import from workbook.{sub}"
    if imported not in table.get(sub, {}) and f"{sub}.{imported}" not in known:
        return f"{at}: imports {imported} from workbook.{sub}, which its __init__ does not export"
    return None


def analyse(package: Path = None) -> dict:
    """Every rule's violations: {rule: [message, ...]}."""
    package = package or PACKAGE
    known = modules(package)
    table = exports(package)
    report = {"not in a subpackage": [], "public module name": [], "private module from outside": [],
              "private name": [], "points up": [], "export missing": [], "workbook import in a function": [],
              "third-party import in a function": [], "module too long": [], "function too long": [],
              "module docstring": [], "cycle": []}
    graph = {name: set() for name in known}
    defined = {}
    for name, path in known.items():
        text = path.read_text()
        lines = text.splitlines()
        tree = ast.parse(text, filename=str(path))
        defined[name] = _defined(tree)
        where = f"workbook/{path.relative_to(package)}"
        own = subpackage_of(name)
        if own is None and name not in TOP_MODULES:
            report["not in a subpackage"].append(f"{where}: put it in a subpackage of LAYER_PLAN")
        last = name.split(".")[-1]
        if own is not None and "." in name and not last.startswith("_") and name not in PUBLIC_MODULES:
            report["public module name"].append(f"{where}: a module private to workbook.{own} starts with _")
        if own is not None and own not in LAYER_PLAN:
            report["not in a subpackage"].append(f"{where}: workbook.{own} is not in LAYER_PLAN")
        doc = ast.get_docstring(tree) or ""
        first = " ".join(doc.split("\n\n")[0].split())
        if not first:
            report["module docstring"].append(f"{where}: no docstring saying the module's one job")
        elif re.search(r"[.?!]\s+[A-Z]", first) or not first.endswith((".", ":")):
            report["module docstring"].append(f"{where}: the docstring's first paragraph is not one sentence "
                                              f"naming the module's job: {first[:80]!r}")
        if len(lines) > MAX_MODULE_LINES:
            report["module too long"].append(f"{where}: {len(lines)} lines (at most {MAX_MODULE_LINES})")
        for f in (n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))):
            length = f.end_lineno - f.lineno + 1
            if length > MAX_FUNCTION_LINES:
                report["function too long"].append(
                    f"{where}:{f.lineno}: {f.name}() is {length} lines (at most {MAX_FUNCTION_LINES})")
        visitor = _Imports()
        visitor.visit(tree)
        for node, nested in visitor.found:
            at = f"{where}:{node.lineno}"
            targets = _targets(node, name, path, known)
            if not targets:
                if nested and name not in SELF_CONTAINED and not (
                        isinstance(node, ast.ImportFrom) and node.module == "__future__"):
                    tops = _top_package(node)
                    line = lines[node.lineno - 1]
                    if all(t in sys.stdlib_module_names for t in tops) or TOP_ONLY & set(tops):
                        report["third-party import in a function"].append(
                            f"{at}: '{line.strip()}' belongs at the top of the module "
                            "(standard library, numpy, scipy, sklearn, pybullet, open3d)")
                    elif "#" not in line:
                        report["third-party import in a function"].append(
                            f"{at}: '{line.strip()}' is inside a function without a comment saying why "
                            "(only a heavy optional dependency may be imported late)")
                continue
            for target, imported in targets:
                if nested and (name, target) not in OPTIONAL_IMPORTS.keys() | LATE_IMPORTS.keys():
                    report["workbook import in a function"].append(
                        f"{at}: imports workbook.{target} inside a function; import it at the top")
                if target in known and target != name:
                    graph[name].add(target)
                if imported and imported.startswith("_") and not imported.startswith("__"):
                    report["private name"].append(f"{at}: imports {target}.{imported}, a private name")
                problem = _crossing(at, target, imported, own, known, table)
                if problem:
                    report["private module from outside"].append(problem)
                    sub_of_target = subpackage_of(target)
                    if sub_of_target and target == sub_of_target:
                        graph[name].add(target)
                tsub = subpackage_of(target)
                if own in LAYER_PLAN and tsub in LAYER_PLAN and LAYER_PLAN.index(tsub) > LAYER_PLAN.index(own):
                    report["points up"].append(f"{at}: workbook.{own} imports workbook.{tsub}, a higher subpackage")
    for sub, names in table.items():
        for public, module in names.items():
            key = f"{sub}.{module}"
            if key not in defined or public not in defined[key]:
                report["export missing"].append(
                    f"workbook/{sub}/__init__.py: exports {public} from {module}, which does not define it")
    report["cycle"] = [" -> ".join(c + [c[0]]) for c in _cycles(graph)]
    return report


def _cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


REPORT = analyse()


@pytest.mark.parametrize("rule", list(REPORT))
def test_layers(rule):
    found = REPORT[rule]
    assert not found, f"{len(found)} x {rule}:\n" + "\n".join(found)


def _outside_imports(text: str, where: str) -> list:
    """Imports of a private workbook module in code outside the package (a notebook cell, a benchmark)."""
    masked = "\n".join("#" + line if line.lstrip().startswith(("%", "!")) else line for line in text.splitlines())
    out = []
    for node in ast.walk(ast.parse(masked)):
        names = []
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("workbook"):
            names = [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names if a.name.startswith("workbook")]
        for dotted in names:
            if any(p.startswith("_") and not p.startswith("__") for p in dotted.split(".")[1:]):
                out.append(f"{where}:{node.lineno}: {dotted}")
    return out


def test_notebooks_and_benchmarks_use_only_the_subpackages_public_names():
    found = []
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        for k, cell in enumerate(json.loads(nb.read_text())["cells"]):
            if cell["cell_type"] == "code":
                found += _outside_imports("".join(cell["source"]), f"{nb.name} cell {k}")
    for bench in sorted((ROOT / "bench").glob("*.py")):
        found += _outside_imports(bench.read_text(), bench.name)
    assert not found, "private workbook modules imported:\n" + "\n".join(found)


def test_no_subpackage_loads_a_heavy_library_when_imported():
    code = ("import importlib, json, sys; out = {}\n"
            f"for sub in {LAYER_PLAN!r}:\n"
            "    before = set(sys.modules); importlib.import_module('workbook.' + sub)\n"
            f"    out[sub] = sorted(m for m in {HEAVY!r} if m in sys.modules)\n"
            "print(json.dumps(out))")
    loaded = {}
    for sub in LAYER_PLAN:   # each in a fresh interpreter, so one's imports cannot hide another's
        one = code.replace(f"for sub in {LAYER_PLAN!r}", f"for sub in {[sub]!r}")
        done = subprocess.run([sys.executable, "-c", one], capture_output=True, text=True, cwd=ROOT, check=True)
        loaded.update(json.loads(done.stdout.strip().splitlines()[-1]))
    assert not {k: v for k, v in loaded.items() if v}, loaded


# The checker itself, on small made-up packages: each rule must catch what it names.
def _fake(tmp_path, files: dict) -> dict:
    root = tmp_path / "workbook"
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return analyse(root)


_INIT = '"""{doc}"""\nfrom .._lazy import attach\n__getattr__, __dir__, __all__ = attach(__name__, {table})\n'


def test_the_checker_catches_each_rule(tmp_path):
    long_function = '"""Long."""\ndef f():\n' + "    x = 1\n" * 90
    report = _fake(tmp_path, {
        "__init__.py": '"""Top."""\n',
        "loose.py": '"""A module outside every subpackage."""\n',
        "base/__init__.py": _INIT.format(doc="Base.", table={"_errors": ["Error", "Ghost"]}),
        "base/_errors.py": '"""Errors."""\nfrom ..geometry import Cloud\nclass Error(Exception): pass\n',
        "base/named.py": '"""A private module without its underscore."""\n',
        "geometry/__init__.py": _INIT.format(doc="Geometry.", table={"_cloud": ["Cloud"]}),
        "geometry/_cloud.py": '"""Clouds."""\nfrom ..base._errors import Error\nfrom ..base import _hidden\n'
                              "import numpy\nclass Cloud: pass\n"
                              "def g():\n    import json\n    import meshcat\n    import tqdm  # optional\n"
                              "    from ..base import Error\n",
        "geometry/_nodoc.py": "x = 1\n",
        "geometry/_two.py": '"""Reads clouds. Also writes them."""\n',
        "geometry/_long.py": long_function + "\n" * 400,
        "geometry/_a.py": '"""A."""\nfrom ._b import y\nx = 1\n',
        "geometry/_b.py": '"""B."""\nfrom ._a import x\ny = 1\n',
        "sim/__init__.py": _INIT.format(doc="Sim.", table={}),
        "sim/_scene.py": '"""Scene."""\nfrom ..geometry import Unexported\n',
    })
    assert any("workbook.base imports workbook.geometry" in m for m in report["points up"])
    assert any("loose.py" in m for m in report["not in a subpackage"])
    assert any("base/named.py" in m for m in report["public module name"])
    assert any("base._errors, a private module" in m for m in report["private module from outside"])
    assert any("Unexported" in m for m in report["private module from outside"])
    assert any("_hidden" in m for m in report["private name"])
    assert any("Ghost" in m for m in report["export missing"])
    assert any("import json" in m for m in report["third-party import in a function"])
    assert any("import meshcat" in m for m in report["third-party import in a function"])
    assert not any("tqdm" in m for m in report["third-party import in a function"])
    assert any("workbook.base inside a function" in m for m in report["workbook import in a function"])
    assert any("_nodoc.py" in m for m in report["module docstring"])
    assert any("_two.py" in m and "not one sentence" in m for m in report["module docstring"])
    assert any("_long.py" in m for m in report["module too long"])
    assert any("f() is 91 lines" in m for m in report["function too long"])
    assert "geometry._a -> geometry._b -> geometry._a" in report["cycle"]


def test_the_checker_passes_a_well_formed_package(tmp_path):
    report = _fake(tmp_path, {
        "__init__.py": '"""Top."""\n',
        "base/__init__.py": _INIT.format(doc="Base.", table={"_errors": ["Error"]}),
        "base/_errors.py": '"""Errors."""\nclass Error(Exception): pass\n',
        "geometry/__init__.py": _INIT.format(doc="Geometry.", table={"_cloud": ["Cloud"]}),
        "geometry/_cloud.py": '"""Clouds."""\nfrom ..base import Error\nclass Cloud: pass\n',
    })
    assert not any(report.values()), {k: v for k, v in report.items() if v}


def test_the_outside_check_catches_a_private_module():
    assert _outside_imports("from workbook.sim._camera import Camera\nfrom workbook.sim import Camera\n", "x")
    assert not _outside_imports("from workbook.sim import Camera\nimport workbook.perception\n", "x")


if __name__ == "__main__":
    total = 0
    for rule, found in REPORT.items():
        total += len(found)
        print(f"== {rule}: {len(found)}")
        print("\n".join("   " + m for m in found))
    print(f"{total} violations")
