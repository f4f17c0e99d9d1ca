"""The repository's shape: the import layers of docs/architecture.md, read from the code's own
imports, and the tracked tree's limits (scripts/check_tree.py, run by .ci/run).

Layers, lowest first: core ``torch_homing`` (torch_homing/, conf/), worlds ``torch_homing.envs``
(envs/), training ``torch_homing.trainers`` (trainers/ but report/), reporting
``torch_homing.trainers.report`` (trainers/report/). A module may import its own layer and the
ones below it, never one above. Every import counts for that rule: at module level, inside a
function, and under ``if TYPE_CHECKING:``. The cycle check counts the imports that run, those
at module level and inside functions (an import moved into a function still closes a cycle);
``if TYPE_CHECKING:`` imports never run and are exempt from it. Imports by name at run time
(``importlib.import_module``) are not seen.
"""

from __future__ import annotations

import ast
import importlib.util
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: import path -> folder, as pyproject.toml's ``[tool.setuptools] package-dir`` maps them
PACKAGE_DIRS = {
    "torch_homing": "torch_homing",
    "torch_homing.envs": "envs",
    "torch_homing.trainers": "trainers",
    "torch_homing.conf": "conf",
}
#: layer name, import-path prefix; the most specific prefix wins, the lower index is the lower layer
LAYERS = (
    ("core", "torch_homing"),
    ("worlds", "torch_homing.envs"),
    ("training", "torch_homing.trainers"),
    ("reporting", "torch_homing.trainers.report"),
)


@dataclass(frozen=True)
class Import:
    source: str  # the importing module
    file: str  # its path, relative to the tree's root
    line: int
    text: str  # the statement as written
    target: str  # the project module it loads
    where: str  # "module", "function" or "type_checking"

    def describe(self) -> str:
        place = {"module": "", "function": ", in a function", "type_checking": ", TYPE_CHECKING"}
        return f"{self.file}:{self.line} `{self.text}`{place[self.where]}"


def modules(root: Path) -> dict[str, Path]:
    """Every module of the package under ``root``, by import path."""
    found = {}
    for package, folder in PACKAGE_DIRS.items():
        base = root / folder
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(base).with_suffix("")
            parts = [p for p in rel.parts if p != "__init__"]
            found[".".join([package, *parts])] = path
    return found


def layer(module: str) -> int:
    """The index in :data:`LAYERS` of the layer ``module`` belongs to."""
    best = max(
        (len(prefix), i)
        for i, (_, prefix) in enumerate(LAYERS)
        if module == prefix or module.startswith(prefix + ".")
    )
    return best[1]


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def imports_of(module: str, path: Path, root: Path, known: set[str]) -> list[Import]:
    """The project modules ``module`` imports, with where each import stands."""
    source = path.read_text()
    tree = ast.parse(source, filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[Import] = []

    def resolve(name: str) -> str | None:
        while name and name not in known:
            name = name.rpartition(".")[0]
        return name or None

    def add(node: ast.stmt, names: list[str], where: str) -> None:
        text = ast.get_source_segment(source, node) or ast.unparse(node)
        for name in names:
            target = resolve(name)
            if target is not None and target != module:
                file = str(path.relative_to(root))
                found.append(Import(module, file, node.lineno, text.split("\n")[0], target, where))

    def visit(nodes: list[ast.stmt], where: str) -> None:
        for node in nodes:
            if isinstance(node, ast.Import):
                add(node, [a.name for a in node.names], where)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative: from the package, up level - 1
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*up, *([base] if base else [])])
                names = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names
                ]
                add(node, names, where)
            elif isinstance(node, ast.If) and _is_type_checking(node.test):
                visit(node.body, "type_checking")
                visit(node.orelse, where)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                visit(node.body, "type_checking" if where == "type_checking" else "function")
            else:  # class bodies, try, with, for, if: their statements, in the same place
                for field in ("body", "orelse", "finalbody", "handlers"):
                    visit([n for n in getattr(node, field, []) if isinstance(n, ast.AST)], where)
                for case in getattr(node, "cases", []):
                    visit(case.body, where)

    visit(tree.body, "module")
    return found


def every_import(root: Path) -> list[Import]:
    found = modules(root)
    return [i for m, p in found.items() for i in imports_of(m, p, root, set(found))]


def layer_problems(imports: list[Import]) -> list[str]:
    """One line per import of a higher layer, naming the file, the line and the import."""
    out = []
    for i in imports:
        if layer(i.target) > layer(i.source):
            src, dst = LAYERS[layer(i.source)][0], LAYERS[layer(i.target)][0]
            out.append(f"{i.describe()}: {src} ({i.source}) imports {dst} ({i.target})")
    return out


def cycles(imports: list[Import]) -> list[list[Import]]:
    """The import cycles among the imports that run (Tarjan's strongly connected components;
    one cycle through each component), each as the imports that close it."""
    edges: dict[str, dict[str, Import]] = {}
    for i in imports:
        if i.where != "type_checking":
            edges.setdefault(i.source, {}).setdefault(i.target, i)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    components: list[list[str]] = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in edges.get(v, {}):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            connect(v)
    found = []
    for component in components:  # the shortest way round from its first module
        inside, start = set(component), component[0]
        parent: dict[str, str] = {}
        frontier = [start]
        while frontier and start not in parent:  # breadth first, inside the component
            after = []
            for v in frontier:
                for w in sorted(edges[v]):
                    if w in inside and w not in parent:
                        parent[w] = v
                        after.append(w)
            frontier = after
        ring = [start]
        while len(ring) == 1 or ring[-1] != start:
            ring.append(parent[ring[-1]])
        ring.reverse()  # start → ... → start
        found.append([edges[a][b] for a, b in zip(ring, ring[1:], strict=False)])
    return found


def problems(root: Path) -> list[str]:
    """Every layer violation and every import cycle of the tree under ``root``."""
    imports = every_import(root)
    out = layer_problems(imports)
    for ring in cycles(imports):
        names = " → ".join([*(i.source for i in ring), ring[0].source])
        out.append(f"import cycle {names}: " + "; ".join(i.describe() for i in ring))
    return out


# -- the layers of this checkout -------------------------------------------------------------------


def test_imports_run_one_way_and_close_no_cycle():
    found = problems(ROOT)
    assert found == [], "\n".join(found)


def test_the_checker_sees_this_tree():
    """Guards against a checker that passes because it reads nothing."""
    imports = every_import(ROOT)
    sources = {i.source for i in imports}
    assert {
        "torch_homing.loss",
        "torch_homing.envs",
        "torch_homing.trainers.train",
        "torch_homing.trainers.report.cli",
    } <= sources
    where = {i.where for i in imports}
    assert where == {"module", "function", "type_checking"}
    assert any(i.target == "torch_homing.trainers.report.jobs" for i in imports)


def test_every_package_is_in_the_wheel():
    """pyproject.toml lists each package explicitly: a new subpackage left out would exist in
    an editable install and be missing from a built wheel."""
    text = (ROOT / "pyproject.toml").read_text()
    listed = set(
        re.findall(r'"(torch_homing[\w.]*)"', text.split("packages = [", 1)[1].split("]")[0])
    )
    found = {m for m, p in modules(ROOT).items() if p.name == "__init__.py"}
    assert found == listed


# -- the checker fails on a violation --------------------------------------------------------------


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    base = {
        "torch_homing/__init__.py": "",
        "torch_homing/conj.py": "import math\n",
        "envs/__init__.py": "from torch_homing import conj\n",
        "trainers/__init__.py": "",
        "trainers/train.py": "from torch_homing.envs import world\n",
        "trainers/report/__init__.py": "",
        "trainers/report/cli.py": "from torch_homing.trainers import train\n",
        "envs/world.py": "import torch_homing.conj\n",
        "conf/__init__.py": "",
    }
    for name, text in {**base, **files}.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    return tmp_path


def test_a_clean_planted_tree_passes(tmp_path):
    assert problems(_tree(tmp_path, {})) == []


def test_a_planted_core_import_of_training_is_named(tmp_path):
    planted = "import math\nimport torch_homing.trainers.train\n"
    found = problems(_tree(tmp_path, {"torch_homing/conj.py": planted}))
    assert found == [
        "torch_homing/conj.py:2 `import torch_homing.trainers.train`: core (torch_homing.conj) "
        "imports training (torch_homing.trainers.train)",
        # and the cycle it closes: train imports a world, which imports the core's conj
        "import cycle torch_homing.conj → torch_homing.trainers.train → torch_homing.envs.world "
        "→ torch_homing.conj: torch_homing/conj.py:2 `import torch_homing.trainers.train`; "
        "trainers/train.py:1 `from torch_homing.envs import world`; envs/world.py:1 "
        "`import torch_homing.conj`",
    ]


@pytest.mark.parametrize(
    ("file", "text", "named"),
    [
        (
            "envs/world.py",
            "from torch_homing.trainers import train\n",
            "envs/world.py:1 `from torch_homing.trainers import train`: worlds",
        ),
        (
            "trainers/train.py",
            "def f():\n    from torch_homing.trainers.report.cli import x\n",
            "trainers/train.py:2 `from torch_homing.trainers.report.cli import x`, in a function: "
            "training (torch_homing.trainers.train) imports reporting",
        ),
        (
            "torch_homing/conj.py",
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
            "    from torch_homing.envs.world import W\n",
            "torch_homing/conj.py:3 `from torch_homing.envs.world import W`, TYPE_CHECKING: core",
        ),
        (
            "torch_homing/conj.py",
            "from . import envs\n",
            "torch_homing/conj.py:1 `from . import envs`: core (torch_homing.conj) imports worlds",
        ),
    ],
)
def test_a_planted_layer_violation_is_named(tmp_path, file, text, named):
    found = [p for p in problems(_tree(tmp_path, {file: text})) if not p.startswith("import cycle")]
    assert len(found) == 1 and found[0].startswith(named), found


def test_a_cycle_hidden_in_a_function_is_named(tmp_path):
    root = _tree(
        tmp_path,
        {
            "trainers/final.py": "from torch_homing.trainers.launch import ExitCode\n",
            "trainers/launch.py": "import os\n\n\ndef check():\n"
            "    from torch_homing.trainers import final\n",
        },
    )
    assert problems(root) == [
        "import cycle torch_homing.trainers.final → torch_homing.trainers.launch → "
        "torch_homing.trainers.final: trainers/final.py:1 `from torch_homing.trainers.launch "
        "import ExitCode`; trainers/launch.py:5 `from torch_homing.trainers import final`, in a "
        "function"
    ]


def test_a_three_module_cycle_is_named_and_type_checking_imports_close_none(tmp_path):
    root = _tree(
        tmp_path,
        {
            "trainers/homing.py": "from torch_homing.trainers import vector\n",
            "trainers/vector.py": "from torch_homing.trainers import adapters\n",
            "trainers/adapters.py": "from torch_homing.trainers.homing import HomingAdapter\n",
            "trainers/metrics.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
            "    from torch_homing.trainers.state import S\n",
            "trainers/state.py": "from torch_homing.trainers.metrics import M\n",
        },
    )
    (cycle,) = problems(root)
    assert cycle.startswith(
        "import cycle torch_homing.trainers.adapters → torch_homing.trainers.homing → "
        "torch_homing.trainers.vector → torch_homing.trainers.adapters: "
    ), cycle
    assert "trainers/vector.py:1 `from torch_homing.trainers import adapters`" in cycle


# -- the tracked tree's limits (scripts/check_tree.py) ---------------------------------------------

spec = importlib.util.spec_from_file_location("check_tree", ROOT / "scripts" / "check_tree.py")
check_tree = importlib.util.module_from_spec(spec)
spec.loader.exec_module(check_tree)


def repo(tmp_path: Path, files: dict[str, bytes]) -> Path:
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    for name, data in files.items():
        (tmp_path / name).write_bytes(data)
    subprocess.run(["git", "-C", str(tmp_path), "add", "."], check=True)
    return tmp_path


# built from parts, so that this file does not hold the paths it tests for
WORK, ROOT_HOME = "/" + "work/exp4", "/" + "root/x"


def test_machine_paths_and_large_files_are_named(tmp_path):
    root = repo(
        tmp_path,
        {
            "notes.md": f"ran in {WORK}/outputs and {ROOT_HOME}\nsee outputs/final and https://a.b/work/x\n".encode(),
            "big.csv": b"0" * (check_tree.MAX_BYTES + 1),
            "image.png": b"\x89PNG\0/work/inside/a/binary",
            "slurm.sh": b"DIR=${SLURM_LOCAL_DIR:-${TMPDIR:-/tmp}/torch-homing-slurm}\n",
        },
    )
    found = check_tree.problems(root)
    assert f"notes.md:1: machine path '{WORK}'" in found
    assert f"notes.md:1: machine path '{ROOT_HOME}'" in found
    assert not any(p.startswith("notes.md:2") for p in found)  # relative paths, URLs
    assert any(p.startswith("big.csv:") and "over the 1 MB" in p for p in found)
    assert not any(p.startswith(("image.png", "slurm.sh")) for p in found)


def test_this_checkout_passes():
    assert check_tree.problems(ROOT) == []
