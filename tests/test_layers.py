"""The layers of docs/architecture.md: no circle between hiscli's packages (grimp), the import-linter contract
of pyproject.toml kept here and broken by a planted upward import, report/ reading only results, and the
lazy edges (plots, effects) staying lazy.  Type-checking imports are left out, as the contract leaves them."""

from __future__ import annotations

import shutil
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import grimp
import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")
NUMERICS = ("model", "rig", "io", "analysis", "fitting", "diagnosis", "study")


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph("hiscli", exclude_type_checking_imports=True)


def _part(module: str) -> str:
    """hiscli.model.halfcar -> model; hiscli.units -> units (a top-level module is its own part)."""
    return module.split(".")[1] if "." in module else module


def package_edges(graph) -> dict[str, set[str]]:
    edges = defaultdict(set)
    for m in graph.modules:
        for i in graph.find_modules_directly_imported_by(m):
            if i.startswith("hiscli.") and _part(m) != _part(i) and "." in m:
                edges[_part(m)].add(_part(i))
    return edges


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One circle of the package graph (depth-first search), or None."""
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(v):
        state[v] = 1
        path.append(v)
        for w in sorted(edges.get(v, ())):
            if state.get(w) == 1:
                return path[path.index(w):] + [w]
            if w not in state and (c := visit(w)):
                return c
        state[v] = 2
        path.pop()
        return None

    for v in sorted(edges):
        if v not in state and (c := visit(v)):
            return c
    return None


def test_find_cycle_finds_a_planted_circle():
    """The search itself: a circle of three is found, a chain is not."""
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_no_circle_between_hiscli_packages(graph):
    edges = package_edges(graph)
    assert {"config", "effects", "model", "rig", "io", "analysis", "fitting", "diagnosis", "study", "report",
            "cli", "plots", "output"} <= set(edges), sorted(edges)  # every package was seen
    cycle = find_cycle(edges)
    detail = ""
    if cycle:
        a, b = cycle[0], cycle[1]
        detail = "; ".join(f"{m} -> {i}" for m in sorted(graph.modules) if _part(m) == a
                           for i in sorted(graph.find_modules_directly_imported_by(m)) if _part(i) == b)
    assert cycle is None, f"circle {' -> '.join(cycle)} ({detail})"


def test_report_only_reads_results(graph):
    """report/ imports, of the packages below it, their results models alone (`<package>.results`)."""
    bad = [f"{m} -> {i}" for m in graph.modules if m.startswith("hiscli.report")
           for i in graph.find_modules_directly_imported_by(m)
           if _part(i) in NUMERICS and not i.endswith(".results")]
    assert bad == []


def _lint_imports(cwd: Path, pythonpath: Path | None = None) -> subprocess.CompletedProcess:
    env = {"PATH": str(LINT_IMPORTS.parent), "HOME": str(cwd)}
    if pythonpath is not None:
        env["PYTHONPATH"] = str(pythonpath)
    return subprocess.run([str(LINT_IMPORTS), "--no-cache", "--no-logo"], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=120)


def test_layers_contract_is_kept():
    res = _lint_imports(ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 kept, 0 broken" in res.stdout, res.stdout


def test_layers_contract_fails_on_a_planted_upward_import(tmp_path):
    """A copy of the package with one module of the model importing the report: the contract of
    pyproject.toml, run on that copy, is broken and names the planted import."""
    shutil.copytree(ROOT / "hiscli", tmp_path / "hiscli", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    (tmp_path / "hiscli" / "model" / "planted.py").write_text("from hiscli.report import findings\n")
    res = _lint_imports(tmp_path, pythonpath=tmp_path)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "BROKEN" in res.stdout, res.stdout
    assert "hiscli.model.planted -> hiscli.report.findings" in res.stdout, res.stdout


def _imported_after(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", f"import sys; {code}; print(sorted(sys.modules))"],
                         capture_output=True, text=True, check=True, cwd=ROOT).stdout
    return eval(out.strip().splitlines()[-1])  # a list of module names, printed by this test


def test_results_do_not_import_the_plotting_layer():
    """The typed results load without `hiscli.plots` or matplotlib: `.plot()` reaches them on demand."""
    mods = _imported_after("import hiscli.model.results, hiscli.fitting.results, hiscli.diagnosis.results, "
                           "hiscli.io.results, hiscli.study.results, hiscli.report.results")
    assert [m for m in mods if m.startswith("hiscli.plots") or m.split(".")[0] == "matplotlib"] == []


def test_every_result_with_a_figure_reaches_its_plotter():
    """Every typed result but `his ride`'s (which has no figure) has its function in `hiscli.plots`; an
    unknown command's summary still says it has none."""
    from matplotlib.figure import Figure

    from hiscli.model.results import RideResult
    from hiscli.plots.results import PLOTTERS
    from hiscli.results import Result

    def subclasses(c):
        for s in c.__subclasses__():
            yield s
            yield from subclasses(s)

    assert set(subclasses(Result)) - set(PLOTTERS) == {RideResult}
    with pytest.raises(NotImplementedError, match="no figure for a summary of 'ride'"):
        RideResult(command="ride").plot()
    from hiscli.study.results import StudyResult

    fig = StudyResult(command="study", study="s", points=3, failed=1, computed=2, cached=0).plot()
    assert isinstance(fig, Figure) and fig.axes


def test_config_loads_no_effect_until_a_config_is_validated():
    """Importing the config loads no effect module nor plug-in; validating a config does."""
    assert [m for m in _imported_after("import hiscli.config") if m.startswith("hiscli.effects")] == []
    mods = _imported_after("from hiscli.config import load_config; load_config('configs/uts-halfcar.yaml')")
    assert {"hiscli.effects.registry", "hiscli.effects.top_mount_compliance"} <= set(mods)


def test_architecture_doc_draws_the_contracts_layers():
    """docs/architecture.md's drawing of the layers is the contract's list, in its order."""
    import re
    import tomllib

    contract = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"][0]
    doc = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    drawing = doc.split("```\n", 2)[1]
    drawn = [re.split(r"\s{2,}", line.strip())[0] for line in drawing.splitlines() if line.strip()]
    assert drawn == contract["layers"]
