"""`his` and every `--help` render cleanly: the help on `his` alone (exit 0), no literal \\b, and the
examples exactly as written (never re-wrapped, no path broken across lines)."""

from __future__ import annotations

import inspect

import pytest

from hiscli.cli.main import WORKFLOW, cli


def _examples(command) -> list[str]:
    """The lines of each `\\b` paragraph of a command's docstring (click prints them unwrapped)."""
    doc = inspect.cleandoc(command.callback.__doc__ if command.callback.__doc__ else command.help or "")
    lines, out, keep = doc.splitlines(), [], False
    for line in lines:
        if line.strip() == "\b":
            keep = True
            continue
        if keep and not line.strip():
            keep = False
        if keep:
            out.append(line.strip())
    return out


def test_his_alone_prints_the_help_and_exits_0(run_his):
    code, out, err = run_his()
    assert code == 0 and err == "", err
    assert out.startswith("Usage: his [OPTIONS] COMMAND") and "Commands:" in out
    assert len(out.splitlines()) > 10  # the help as printed by --help, not squeezed onto one line
    assert out == run_his("--help")[1]


@pytest.mark.parametrize("name", [None, *WORKFLOW])
def test_help_renders_cleanly(run_his, name):
    args = [name, "--help"] if name else ["--help"]
    code, out, err = run_his(*args)
    assert code == 0 and err == "", err
    assert "\\b" not in out and "\b" not in out, out
    command = cli.get_command(None, name) if name else cli
    examples = _examples(command)
    assert examples, f"{name}: no examples paragraph (\\b on its own line before it)"
    printed = [line.strip() for line in out.splitlines()]
    for ex in examples:
        assert ex in printed, f"{name}: example line re-wrapped or missing: {ex!r}\n{out}"
    # no path broken across lines: every path of the docstring appears whole in the help
    doc = command.callback.__doc__ if name else cli.help
    for token in {t.strip('",') for t in doc.split() if "/" in t and not t.startswith("-")}:
        assert token in out, f"{name}: {token!r} broken in the help\n{out}"


def test_his_help_lists_every_command_without_importing_one():
    """`his --help` reads WORKFLOW's summaries: no command module (nor pandas, matplotlib) is imported."""
    import subprocess
    import sys

    code = ("import sys; from hiscli.cli.main import main; main(['--help']); "
            "print(sorted(m for m in sys.modules "
            "if m.startswith('hiscli.cli.') or m in ('pandas', 'matplotlib')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "['hiscli.cli.main']", out
    for name in WORKFLOW:
        assert f"  {name}  " in out or f"  {name} " in out, f"{name} not listed\n{out}"


def test_each_command_summary_fits_its_line():
    """The listing keeps one line per command at 80 columns (2 + 14 + 2 for the name column)."""
    for name, (_, summary) in WORKFLOW.items():
        assert len(name) <= 14 and len(summary) <= 80 - 18, (name, len(summary))
