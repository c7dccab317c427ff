"""The package's import graph: two layers (the library never imports the study), no module
imports one that imports it back, every module imports on its own, in any order, and the core
library runs without any extra installed."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "egocp"


def modules() -> dict:
    """``{dotted name: (path, is_package)}`` of every module of egocp."""
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


def import_graph() -> dict:
    """``{module: set of egocp modules it imports}``, counting imports inside functions too
    (an import hidden in a function is still a dependency). ``from . import name`` points at
    the submodule ``name`` where one exists, else at the package."""
    mods = modules()

    def owner(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph = {m: set() for m in mods}
    for mod, (path, is_pkg) in mods.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    base = ".".join(base[:len(base) - node.level + 1] + ([node.module] if node.module else []))
                else:
                    base = node.module or ""
                subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in mods]
                targets = subs if len(subs) == len(node.names) else [base, *subs]
            else:
                continue
            for t in targets:
                t = owner(t) if t.startswith("egocp") else None
                if t and t != mod:
                    graph[mod].add(t)
    return graph


def cycles(graph: dict) -> list:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_one_that_imports_it_back():
    assert cycles(import_graph()) == []


def test_the_cycle_check_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(graph) == [["a", "b", "c"]]


def test_the_data_layer_is_one_way():
    graph = import_graph()
    # the file format knows nothing of the synthetic world; the generator writes that format
    assert not {m for m in graph["egocp.data.epic_fields"] if m.startswith("egocp.data.synthetic")}
    assert "egocp.data.loader" not in {m for s in ("egocp.data.synthetic", "egocp.data.synthetic.generate")
                                       for m in graph[s]}


def test_every_module_imports_in_reverse_order_in_a_fresh_interpreter():
    names = sorted((m for m in modules() if not m.endswith("__main__")), reverse=True)
    code = "import importlib\nfor n in %r:\n    importlib.import_module(n)\nprint('ok')" % names
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr[-3000:]


# --- two layers ---------------------------------------------------------------------------

#: The command line sits above both layers (it runs library and study commands).
ABOVE_BOTH = ("egocp.cli", "egocp.__main__")


def in_package(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def study_imports_of_the_library(graph: dict) -> dict:
    """``{library module: [study modules it imports]}`` for every offending library module."""
    out = {}
    for mod, targets in graph.items():
        if in_package(mod, "egocp.study") or any(in_package(mod, top) for top in ABOVE_BOTH):
            continue
        bad = sorted(t for t in targets if in_package(t, "egocp.study"))
        if bad:
            out[mod] = bad
    return out


def test_the_library_never_imports_the_study():
    assert study_imports_of_the_library(import_graph()) == {}


def test_the_layer_check_finds_a_library_module_that_imports_the_study():
    graph = {"egocp.conformal.split": {"egocp.study.anchors"}, "egocp.study.anchors": {"egocp.geometry"},
             "egocp.cli.reproduce": {"egocp.study.run.reproduce"}, "egocp.geometry": set()}
    assert study_imports_of_the_library(graph) == {"egocp.conformal.split": ["egocp.study.anchors"]}


def test_the_layers_are_folders():
    # where Python's import system finds each module (not the path its name was derived from)
    import importlib.util

    graph = import_graph()
    study = {m for m in graph if in_package(m, "egocp.study")}
    assert {"egocp.study.anchors", "egocp.study.tables.gap", "egocp.study.pages", "egocp.study.report",
            "egocp.study.run.reproduce"} <= study
    found = {m: Path(importlib.util.find_spec(m).origin).resolve() for m in graph}
    misplaced = sorted(m for m, origin in found.items()
                       if origin.is_relative_to((PACKAGE / "study").resolve()) != (m in study))
    assert not misplaced, f"modules whose layer is not their folder: {misplaced}"
    assert {p.resolve() for p in (PACKAGE / "study").rglob("*.py")} <= {found[m] for m in study}


def _run_isolated(code: str, blocked=()) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter where importing any of ``blocked`` fails as if the
    package were not installed (a core-only environment, in-process)."""
    guard = (
        "import sys\n"
        "class _Absent:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        f"        if name.split('.')[0] in {set(blocked)!r}:\n"
        "            raise ModuleNotFoundError(f'No module named {name!r}', name=name.split('.')[0])\n"
        "sys.meta_path.insert(0, _Absent())\n"
    )
    return subprocess.run([sys.executable, "-c", guard + code], capture_output=True, text=True, timeout=120)


#: What ``pip install egocp`` does not bring (every extra's packages).
EXTRAS_ONLY = ("pandas", "pyarrow", "matplotlib", "torch", "kornia", "cv2", "numba", "transformers", "safetensors",
               "tqdm", "sklearn", "distributed", "papermill", "yaml", "nbformat", "IPython")


def test_the_command_line_imports_no_subcommand_to_build_its_parser():
    proc = _run_isolated(
        "import sys\nfrom egocp.cli import build_parser\nbuild_parser()\n"
        "print(sorted(m for m in sys.modules if m.startswith('egocp') or m in ('numpy', 'scipy')))")
    assert proc.returncode == 0, proc.stderr
    loaded = eval(proc.stdout)
    assert set(loaded) <= {"egocp", "egocp._lazy", "egocp._io", "egocp.cli", "egocp.cli.calibrate", "egocp.cli.evo", "egocp.cli.flags",
                           "egocp.cli.compare", "egocp.cli.forecast",
                           "egocp.cli.synth", "egocp.cli.weights", "egocp.cli.reproduce"}, loaded


def test_the_core_library_runs_without_any_extra(tmp_path):
    """PoseCP, the readers, alignment and egocp calibrate (JSON and per-frame CSV) with every
    extra's packages unimportable; a call that needs an extra names it in one line."""
    code = f"""
import json, numpy as np
from pathlib import Path
from scipy.spatial.transform import Rotation
from egocp import PoseCP
from egocp.geometry import Poses
from egocp.data import Trajectory, write_tum, read_tum
from egocp.cli import main
rng = np.random.default_rng(0)
n = 400
gt = Poses(Rotation.random(n, random_state=1).as_matrix(), rng.normal(size=(n, 3)))
noise = Rotation.from_rotvec(rng.normal(scale=0.01, size=(n, 3))).as_matrix()
est = Poses(gt.R @ noise, gt.c + rng.normal(scale=0.01, size=(n, 3)))
t = np.arange(n) / 30.0
root = Path({str(tmp_path)!r})
write_tum(root / "gt.txt", Trajectory(t, gt)); write_tum(root / "est.txt", Trajectory(t, est))
cp = PoseCP(alpha=0.1).calibrate(gt[:200], est[:200])
assert 0.8 < cp.covers(gt[200:], est[200:]).mean() <= 1.0
rc = main(["calibrate", "--cal-est", str(root / "est.txt"), "--cal-gt", str(root / "gt.txt"),
           "--json", str(root / "s.json"), "--per-frame", str(root / "f.csv")])
assert rc == 0, rc
assert json.loads((root / "s.json").read_text())["n_pairs"] == n
assert (root / "f.csv").read_text().splitlines()[0] == "set,timestamp,score,rotation_error_deg,centre_error,radius,covered,difficulty,quartile"
rc = main(["calibrate", "--cal-est", str(root / "est.txt"), "--cal-gt", str(root / "gt.txt"),
           "--plot", str(root / "p.png")])
assert rc == 2 and not (root / "p.png").exists()
import sys
print(sorted(m for m in {EXTRAS_ONLY!r} if m in sys.modules))
"""
    proc = _run_isolated(code, blocked=EXTRAS_ONLY)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip().splitlines()[-1] == "[]"
    assert "needs matplotlib, which is not installed: pip install 'egocp[plot]'" in proc.stderr


#: The study's layers, lowest first: the spine and the tables over it, the pages, the report,
#: the run (with the notebooks' set-up). A module imports only from its own layer or below.
STUDY_LAYERS = ("tables", "egocp.study.pages", "egocp.study.report", "egocp.study.run")


def study_layer(module: str) -> int | None:
    if not in_package(module, "egocp.study") or module == "egocp.study":
        return None
    if module == "egocp.study.notebook":
        return STUDY_LAYERS.index("egocp.study.run")
    for i, package in enumerate(STUDY_LAYERS[1:], start=1):
        if in_package(module, package):
            return i
    return 0


def upward_study_imports(graph: dict) -> list:
    """``(module, target)`` pairs where a study module imports a higher study layer."""
    return sorted((m, t) for m, targets in graph.items() for t in targets
                  if study_layer(m) is not None and study_layer(t) is not None and study_layer(t) > study_layer(m))


def test_inside_the_study_imports_point_down():
    assert upward_study_imports(import_graph()) == []


def test_the_study_layer_check_finds_a_page_that_imports_the_report():
    graph = {"egocp.study.pages.gap": {"egocp.study.report.latex", "egocp.study.anchors"},
             "egocp.study.run.reproduce": {"egocp.study.pages.gap"}, "egocp.study.anchors": set()}
    assert upward_study_imports(graph) == [("egocp.study.pages.gap", "egocp.study.report.latex")]


# --- module size and the notebooks' page calls ----------------------------------------------

#: The most lines a module of the study may have (a longer one holds more than one role).
MAX_STUDY_MODULE_LINES = 600


def long_modules(package: Path = PACKAGE / "study", limit: int = MAX_STUDY_MODULE_LINES) -> dict:
    """``{path relative to package's parent: lines}`` of every module under ``package`` longer
    than ``limit`` lines."""
    out = {}
    for path in sorted(package.rglob("*.py")):
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > limit:
            out[path.relative_to(package.parent).as_posix()] = n
    return out


def test_no_study_module_is_longer_than_600_lines():
    offenders = long_modules()
    assert not offenders, (f"study modules above {MAX_STUDY_MODULE_LINES} lines (split each by role): "
                           + ", ".join(f"{p} ({n})" for p, n in sorted(offenders.items(), key=lambda x: -x[1])))


def test_the_size_check_finds_a_long_module(tmp_path):
    study = tmp_path / "study"
    (study / "pages").mkdir(parents=True)
    (study / "short.py").write_text("x = 1\n" * 600)
    (study / "pages" / "long.py").write_text("x = 1\n" * 601)
    assert long_modules(study) == {"study/pages/long.py": 601}


NOTEBOOKS = PACKAGE.parent / "notebooks"


def notebook_page_calls(notebook: Path) -> dict:
    """``{(module, name): found}``: every ``alias.name`` a notebook's code reads from a page
    module it imports (``from egocp.study.pages import gap as plots`` ... ``plots.coverage_figure``),
    and whether that module has it. The modules are imported as the notebook's line imports them."""
    import json
    from types import ModuleType

    cells = json.loads(notebook.read_text(encoding="utf-8"))["cells"]
    code = "\n".join(line for c in cells if c["cell_type"] == "code"
                     for line in "".join(c["source"]).splitlines() if not line.lstrip().startswith(("%", "!")))
    tree = ast.parse(code, str(notebook))
    aliases = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module == "egocp.study.pages":
            names = [a.name for a in node.names]
            scope = {}
            exec(f"from egocp.study.pages import {', '.join(names)}", scope)   # as the notebook does
            for a in node.names:
                if isinstance(scope[a.name], ModuleType):
                    aliases[a.asname or a.name] = scope[a.name]
    return {(aliases[n.value.id].__name__, n.attr): hasattr(aliases[n.value.id], n.attr) for n in ast.walk(tree)
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id in aliases}


def test_every_page_name_the_notebooks_call_exists():
    calls = {nb.name: notebook_page_calls(nb) for nb in sorted(NOTEBOOKS.glob("*.ipynb"))}
    assert sum(map(len, calls.values())) > 50, calls          # the pages' figures and sentences are called
    missing = sorted(f"{nb}: {mod}.{name}" for nb, found in calls.items()
                     for (mod, name), ok in found.items() if not ok)
    assert not missing, missing


def test_every_module_without_its_extra_names_the_extra_in_one_line():
    """Importing any egocp module where no extra is installed either works or raises
    MissingExtraError ("... pip install 'egocp[<extra>]'"), never a bare ModuleNotFoundError."""
    code = """
import importlib, pkgutil, egocp
from egocp._extras import MissingExtraError
bare, hinted = [], 0
for m in pkgutil.walk_packages(egocp.__path__, "egocp."):
    if m.name.endswith("__main__"):
        continue
    try:
        importlib.import_module(m.name)
    except MissingExtraError as exc:
        assert "pip install 'egocp[" in str(exc) and "\\n" not in str(exc), (m.name, str(exc))
        hinted += 1
    except ImportError as exc:
        bare.append((m.name, repr(exc)))
print(hinted, bare)
"""
    proc = _run_isolated(code, blocked=EXTRAS_ONLY)
    assert proc.returncode == 0, proc.stderr[-3000:]
    hinted, bare = proc.stdout.strip().split(" ", 1)
    assert bare == "[]" and int(hinted) >= 10, proc.stdout      # egocp.study: one (its package)
