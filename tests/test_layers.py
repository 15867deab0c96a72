"""The package's layers (issue 15): every module may import only from its own
layer or a lower one, never in a cycle, never another module's _private name,
and at the top of the module. Read from the source with `ast`, nothing is
imported. Also: no module above 400 lines, no function above 80.

Run `python tests/test_layers.py` for the whole list of what breaks a rule.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "workbook"

# The layer plan, lowest first (README "Layout" draws it). A module is named by
# its dotted path inside `workbook` ("exercises.camera"); "exercises.*" covers
# every module of that subpackage, and a subpackage's __init__ is its own name.
# One change from /work/notes/layers.md: cloud sits below the simulation, since
# the camera makes Clouds (camera.frame_to_cloud) and cloud imports nothing above
# the foundation.
LAYER_PLAN = [
    ("foundation", ["__init__", "errors", "resources", "transforms", "yamlio", "fields", "failures", "scaleout",
                    "footprint"]),
    ("description", ["catalogue", "fingerprint", "worlds", "textures", "robot_model"]),
    ("cloud", ["cloud"]),
    ("simulation", ["robot", "scene", "collision", "camera", "stability"]),
    ("stages", ["organised", "filters", "segmentation", "clustering", "comparator", "neighbourhood", "stages"]),
    ("pipeline", ["perception", "writeup_order"]),
    ("features", ["features"]),
    ("learning", ["capture", "card", "classifier", "training"]),
    ("recognition", ["fragments", "recognition", "survey"]),
    ("planning", ["planning"]),
    ("picking", ["grasps", "motions", "picker"]),
    ("display", ["palette", "plots", "plots_recognition", "viewer", "viewer_robot"]),
    ("jobs", ["sorting", "clutter", "teach", "grading", "exercises", "exercises.*", "importer", "sdf",
              "cli", "cli_args", "cli_commands", "cli_common", "cli_perception", "cli_recognition", "cli_run", "__main__"]),
]
LAYERS = {name: k for k, (_, names) in enumerate(LAYER_PLAN) for name in names}

MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 80
# Third-party packages that always go at the top of a module (never lazy).
TOP_ONLY = {"numpy", "scipy", "sklearn", "pybullet", "open3d"}
# The three exceptions to "imports at the top", each with its reason.
SELF_CONTAINED = {  # modules whose functions import what they use in their own body
    "exercises.solutions": "each function's source becomes a notebook's solution cell, imports and all",
}
OPTIONAL_IMPORTS = {  # (module, workbook module it imports inside a function, guarded by ImportError)
    ("exercises._core", "exercises.solutions"): "a copy of the workbook handed out to learners has no solutions",
}
LATE_IMPORTS = {  # (module, workbook module it imports inside a function, at the point it is needed)
    ("cli", "cli_commands"): "--help and usage errors answer before Open3D, scikit-learn and Matplotlib load",
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts.pop()
    return ".".join(parts)


def modules() -> dict:
    """name -> path of every workbook module."""
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py")) if ".ipynb_checkpoints" not in p.parts}


def layer_of(name: str):
    if name in LAYERS:
        return LAYERS[name]
    package = name.rsplit(".", 1)[0] + ".*" if "." in name else None
    return LAYERS.get(package)


def _package_of(name: str, path: Path) -> list:
    """The package a relative import in module `name` starts from, as parts."""
    parts = name.split(".") if name != "__init__" else []
    return parts if path.name == "__init__.py" else parts[:-1]


def _resolve(node: ast.ImportFrom, name: str, path: Path, known: dict):
    """[(target module, imported name or None)] of a workbook import; [] for any other."""
    if node.level == 0:
        if not (node.module or "").split(".")[0] == "workbook":
            return []
        base = (node.module or "").split(".")[1:]
    else:
        start = _package_of(name, path)
        base = (start[:len(start) - (node.level - 1)] if node.level > 1 else start) + \
            (node.module.split(".") if node.module else [])
    module = ".".join(base) or "__init__"
    out = []
    for alias in node.names:
        sub = ".".join(base + [alias.name])
        if sub in known:                          # `from . import camera`: the module itself
            out.append((sub, None))
        else:
            out.append((module, alias.name))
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


def _functions(tree):
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


def analyse() -> dict:
    """Every rule's violations: {rule: [message, ...]}; plus the import graph."""
    known = modules()
    report = {"missing from the table": [], "private name": [], "points up": [],
              "workbook import in a function": [], "third-party import in a function": [],
              "module too long": [], "function too long": [], "cycle": []}
    graph = {name: set() for name in known}
    for name, path in known.items():
        text = path.read_text()
        lines = text.splitlines()
        tree = ast.parse(text, filename=str(path))
        where = f"workbook/{path.relative_to(PACKAGE)}"
        if layer_of(name) is None:
            report["missing from the table"].append(
                f"{where}: module '{name}' is not in tests/test_layers.py's LAYER_PLAN: add it to its layer")
        if len(lines) > MAX_MODULE_LINES:
            report["module too long"].append(f"{where}: {len(lines)} lines (at most {MAX_MODULE_LINES})")
        for f in _functions(tree):
            length = f.end_lineno - f.lineno + 1
            if length > MAX_FUNCTION_LINES:
                report["function too long"].append(
                    f"{where}:{f.lineno}: {f.name}() is {length} lines (at most {MAX_FUNCTION_LINES})")
        visitor = _Imports()
        visitor.visit(tree)
        seen = set()
        for node, nested in visitor.found:
            at = f"{where}:{node.lineno}"
            targets = _resolve(node, name, path, known) if isinstance(node, ast.ImportFrom) else \
                [(a.name[len("workbook."):] or "__init__", None) for a in node.names
                 if a.name == "workbook" or a.name.startswith("workbook.")]
            if not targets:
                if nested and name not in SELF_CONTAINED and not (
                        isinstance(node, ast.ImportFrom) and node.module == "__future__"):
                    tops = _top_package(node)
                    stdlib = all(t in sys.stdlib_module_names for t in tops)
                    line = lines[node.lineno - 1]
                    if stdlib or TOP_ONLY & set(tops):
                        report["third-party import in a function"].append(
                            f"{at}: '{line.strip()}' belongs at the top of the module "
                            "(standard library, numpy, scipy, sklearn, pybullet, open3d)")
                    elif "#" not in line:
                        report["third-party import in a function"].append(
                            f"{at}: '{line.strip()}' is inside a function without a comment saying why "
                            "(only a heavy optional dependency may be imported late)")
                continue
            for target, imported in targets:
                if (node.lineno, target) in seen and not (imported or "").startswith("_"):
                    continue
                seen.add((node.lineno, target))
                if nested and (name, target) not in OPTIONAL_IMPORTS.keys() | LATE_IMPORTS.keys():
                    report["workbook import in a function"].append(
                        f"{at}: imports workbook.{target} inside a function; import it at the top")
                if target != name:
                    graph[name].add(target)
                private_module = any(p.startswith("_") and not p.startswith("__") for p in target.split("."))
                same_package = target.split(".")[:-1] == _package_of(name, path)
                if private_module and not same_package:
                    report["private name"].append(f"{at}: imports the private module workbook.{target}")
                if imported and imported.startswith("_") and not imported.startswith("__"):
                    report["private name"].append(f"{at}: imports {target}.{imported}, a private name")
                low, high = layer_of(name), layer_of(target)
                if low is not None and high is not None and high > low:
                    report["points up"].append(
                        f"{at}: {name} ({_layer_name(low)}) imports {target} ({_layer_name(high)}), a higher layer")
    report["cycle"] = [" -> ".join(c + [c[0]]) for c in _cycles(graph)]
    return report


def _layer_name(k: int) -> str:
    return f"{k} {LAYER_PLAN[k][0]}"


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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


REPORT = analyse()


@pytest.mark.parametrize("rule", list(REPORT))
def test_layers(rule):
    found = REPORT[rule]
    assert not found, f"{len(found)} x {rule}:\n" + "\n".join(found)


# The checker itself, on small made-up packages: each rule must catch what it names.
def _fake(tmp_path, monkeypatch, files: dict) -> dict:
    root = tmp_path / "workbook"
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", root)
    return analyse()


def test_the_checker_catches_each_rule(tmp_path, monkeypatch):
    long_function = "def f():\n" + "    x = 1\n" * 90
    report = _fake(tmp_path, monkeypatch, {
        "__init__.py": "",
        "errors.py": "from .cloud import Cloud\n",                 # up, and a cycle with cloud
        "cloud.py": "from .errors import _hidden\nimport numpy\n"  # a private name
                    "def g():\n    import json\n    import meshcat\n    import tqdm  # optional\n"
                    "    from . import camera\n",
        "camera.py": "",
        "newthing.py": long_function + "\n" * 400,
    })
    assert any(m.startswith("workbook/errors.py:1: errors (0 foundation) imports cloud") for m in report["points up"])
    assert report["cycle"] == ["cloud -> errors -> cloud"]
    assert any("_hidden" in m for m in report["private name"])
    assert any("import json" in m for m in report["third-party import in a function"])
    assert any("import meshcat" in m for m in report["third-party import in a function"])
    assert not any("tqdm" in m for m in report["third-party import in a function"])
    assert any("workbook.camera inside a function" in m for m in report["workbook import in a function"])
    assert any("'newthing'" in m and "add it" in m for m in report["missing from the table"])
    assert any("newthing.py" in m for m in report["module too long"])
    assert any("f() is 91 lines" in m for m in report["function too long"])


if __name__ == "__main__":
    total = 0
    for rule, found in REPORT.items():
        total += len(found)
        print(f"== {rule}: {len(found)}")
        print("\n".join("   " + m for m in found))
    print(f"{total} violations")
