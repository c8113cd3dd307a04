"""The docs cannot go stale: every command of docs/walkthrough.md (here) and the README's blocks
(tests/test_docs_readme.py) run in order (exit 0) in a fresh folder holding the repository's inputs, and
the printed lines the walkthrough shows match what the tool prints (`...` skips lines, or any text
within a line).  Nothing a user reads points outside the repository.

`python tests/test_docs.py [README.md|docs/walkthrough.md]` runs the blocks and prints what each printed,
to update the page by hand."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
INPUTS = ("configs", "data", "rig_data")  # what the documented commands read
SETUP = re.compile(r"^\s*(make setup|\. \.venv/bin/activate)\b")  # the environment this test already has


def blocks(doc: Path, section: str | None = None) -> list[tuple[str, str | None]]:
    """(shell commands, the printed output shown right after them or None) for each ```sh block (of the
    `## section` only, if given)."""
    text = doc.read_text(encoding="utf-8")
    if section is not None:
        text = text.split(f"\n## {section}\n", 1)[1].split("\n## ", 1)[0]
    fence = re.compile(r"^```(\w*)\n(.*?)^```\n", re.M | re.S)
    found = list(fence.finditer(text))
    out = []
    for i, m in enumerate(found):
        if m.group(1) != "sh":
            continue
        nxt = found[i + 1] if i + 1 < len(found) else None
        shown = nxt.group(2) if nxt and nxt.group(1) == "" and nxt.start() == m.end() else None
        lines = []
        for line in m.group(2).splitlines():
            for part in line.split("&&"):
                if not SETUP.match(part):
                    lines.append(part.strip() if "&&" in line else part)
        out.append(("\n".join(lines), shown))
    return out


def _norm(line: str) -> str:
    return " ".join(line.split())


def matches(shown: str, printed: str) -> str | None:
    """None if the shown lines appear in `printed` in order, each right after the one before (`...` alone
    skips any lines; within a line it stands for any text; runs of spaces count as one), else what is
    missing.  The first shown line may come anywhere."""
    got = [_norm(x) for x in printed.splitlines()]
    pos, skip = 0, True
    for want in (_norm(x) for x in shown.splitlines()):
        if want == "...":
            skip = True
            continue
        pat = re.compile(".*?".join(re.escape(p) for p in want.split("...")) + "$")
        for j in range(pos, len(got)):
            if pat.match(got[j]):
                pos, skip = j + 1, False
                break
            if not skip and j == pos:  # without `...` the next line must follow at once
                return f"expected {want!r}\nat printed line {j + 1}: {got[j]!r}"
        else:
            return f"expected {want!r} (not printed after line {pos})"
    return None


def workspace(tmp: Path) -> Path:
    """A fresh folder with the repository's inputs linked in (read-only use) and no runs/ or results/."""
    for name in INPUTS:
        (tmp / name).symlink_to(ROOT / name, target_is_directory=True)
    return tmp


def run_block(commands: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "COLUMNS": "200"}
    return subprocess.run(["bash", "-e", "-o", "pipefail", "-c", commands], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=1200)


def readme_blocks() -> list[tuple[str, str | None]]:
    """Every ```sh block of the README but the opening `make all` / `make test` (this test runs inside
    `make test`): the Quick start first, then the sections after it, in order."""
    return [b for b in blocks(ROOT / "README.md") if not b[0].lstrip().startswith("make ")]


def run_doc(doc: Path, cwd: Path, section: str | None = None, found=None) -> None:
    for i, (commands, shown) in enumerate(found if found is not None else blocks(doc, section)):
        r = run_block(commands, cwd)
        where = f"{doc.name}, block {i + 1}:\n{commands}"
        assert r.returncode == 0, f"{where}\nexit {r.returncode}\n{r.stderr[-3000:]}"
        assert "Traceback" not in r.stderr, f"{where}\n{r.stderr[-3000:]}"
        if shown is not None:
            problem = matches(shown, r.stdout)
            assert problem is None, f"{where}\n{problem}\n--- printed:\n{r.stdout}"


def test_matcher():
    printed = "a  1\nb 2\nc 3\nd 4\n"
    assert matches("a 1\nb 2", printed) is None
    assert matches("a 1\n...\nd 4", printed) is None
    assert matches("b ...\n...\nd 4", printed) is None
    assert matches("a 1\nc 3", printed) is not None  # a line dropped without `...`
    assert matches("a 1\nb 3", printed) is not None
    assert matches("d 4\na 1", printed) is not None  # order
    assert matches("c 3\nd 4", printed) is None


def make_all_results(cwd: Path) -> dict[str, str]:
    """A results/ tree like `make all`'s in `cwd`: {folder: its summary.json text}."""
    made = {}
    for rel in ("predict/table3-mc1", "predict/mc4-anti-oppositional", "fit-free/paper", "diagnose/nominal",
                "report"):
        (cwd / "results" / rel).mkdir(parents=True)
        made[rel] = f'{{"command": "{rel.split("/")[0]}", "made_by": "make all"}}'
        (cwd / "results" / rel / "summary.json").write_text(made[rel])
    return made


def assert_untouched(cwd: Path, made: dict[str, str]) -> None:
    """results/ holds, byte for byte, what `make_all_results` wrote, and nothing more."""
    found = {str(p.parent.relative_to(cwd / "results")): p.read_text()
             for p in (cwd / "results").rglob("summary.json")}
    assert found == made
    assert sorted(p.name for p in (cwd / "results").iterdir()) == ["diagnose", "fit-free", "predict",
                                                                   "report"]


@pytest.mark.slow
def test_walkthrough_runs_beside_make_all_results_and_earlier_runs(tmp_path):
    """As a new user would, after `make all` and the README (tests/test_docs_readme.py runs that, on
    another worker): the walkthrough, in a folder that already holds a results/ tree like make's and an
    earlier run under runs/; both stay byte for byte untouched."""
    cwd = workspace(tmp_path)
    made = make_all_results(cwd)
    earlier = cwd / "runs" / "predict-mc1-ao-10bar-20261215-093012" / "summary.json"
    earlier.parent.mkdir(parents=True)
    earlier.write_text('{"command": "predict", "made_by": "the Quick start"}')
    run_doc(ROOT / "docs" / "walkthrough.md", cwd)
    assert_untouched(cwd, made)
    assert earlier.read_text() == '{"command": "predict", "made_by": "the Quick start"}'
    assert sorted(p.name for p in (cwd / "runs").iterdir()) == [earlier.parent.name, "walkthrough"]


def test_the_documented_blocks_are_found():
    readme, walk = readme_blocks(), blocks(ROOT / "docs" / "walkthrough.md")
    assert len(readme) >= 3 and readme[0] == blocks(ROOT / "README.md", "Quick start")[0]
    quick = readme[0][0]
    assert "make setup" not in quick and "his report runs" in quick
    assert len(walk) >= 9 and sum(s is not None for _, s in walk) >= 8
    for commands, _ in readme + walk:
        assert "results" not in commands.replace("--measured-modes", ""), commands  # never make all's folder


def python_block(doc: Path, name: str) -> tuple[str, str]:
    """The ```python block after `<!-- name -->` (as tests/test_effect_plugin.py finds the plug-in of
    docs/effects-plugins.md) and the printed output shown in the next plain ``` block."""
    text = doc.read_text(encoding="utf-8")
    block = rf"<!-- {name} -->\s*```python\n(.*?)^```\n"
    m = re.search(block + r"(?:(?!```).)*?^```\n(.*?)^```", text, re.S | re.M)
    assert m, f"{doc.name} lost its {name} block"
    return m.group(1), m.group(2)


@pytest.mark.slow
def test_the_api_page_runs_a_diagnosis_prints_its_table_and_saves_its_figure(tmp_path):
    """docs/api.md's block, run as it stands in a fresh folder: exit 0, the lines it shows, its figure and
    the output folder written."""
    code, shown = python_block(ROOT / "docs" / "api.md", "api-diagnose")
    assert "hiscli.api.diagnose(" in code and ".table()" in code and ".plot()" in code
    cwd = workspace(tmp_path)
    r = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=1200,
                       env={**os.environ, "COLUMNS": "200", "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr[-3000:]
    problem = matches(shown, r.stdout)
    assert problem is None, f"{problem}\n--- printed:\n{r.stdout}"
    assert (cwd / "diagnosis.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (cwd / "runs" / "diagnose-valve" / "summary.json").is_file()
    assert (cwd / "runs" / "diagnose-valve" / "report.md").is_file()


USER_FACING = ["README.md", "docs/**/*.md", "configs/*.yaml", "rig_data/README.md"]


def test_nothing_a_user_reads_points_outside_the_repository(run_his):
    files = sorted({p for pat in USER_FACING for p in ROOT.glob(pat)})
    assert len(files) >= 8
    texts = {str(p.relative_to(ROOT)): p.read_text(encoding="utf-8") for p in files}
    from hiscli.cli.main import WORKFLOW

    texts.update({f"his {n} --help": run_his(n, "--help")[1] for n in WORKFLOW})
    for name, text in texts.items():
        assert "../shared" not in text and "/work/" not in text, name
        for link in re.findall(r"\]\(([^)#\s]+)", text):  # Markdown links: inside the repository, existing
            if re.match(r"[a-z]+:", link):
                raise AssertionError(f"{name}: links out: {link}")
            base = (ROOT / name).parent if (ROOT / name).exists() else ROOT
            target = (base / link).resolve()
            assert ROOT in target.parents and target.exists(), f"{name}: {link}"
        for path in re.findall(r"`((?:docs|configs|data)/[\w./-]+\.(?:md|yaml|csv))`", text):
            assert (ROOT / path).exists(), f"{name}: `{path}` does not exist"


def test_the_contracts_are_copied_verbatim(shared):
    for name in ("recording-format", "effects", "rig-of-record", "cli-contract", "daq-import"):
        copy = (ROOT / "docs" / "specs" / f"{name}.md").read_text(encoding="utf-8")
        header, body = copy.split("\n\n", 1)
        assert header.startswith("> The project's contract") and "\n" not in header
        assert body == (shared / "specs" / f"{name}.md").read_text(encoding="utf-8"), name


if __name__ == "__main__":  # print what each block prints, to update the docs
    import tempfile

    for arg in sys.argv[1:] or ["docs/walkthrough.md"]:
        with tempfile.TemporaryDirectory() as tmp:
            cwd = workspace(Path(tmp))
            for commands, _ in blocks(ROOT / arg, "Quick start" if arg == "README.md" else None):
                r = run_block(commands, cwd)
                print(f"$ {commands}\n{r.stdout}{r.stderr if r.returncode else ''}[exit {r.returncode}]\n")
