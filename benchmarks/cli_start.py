"""`his --help` against `his --version`, each a fresh process: the help lists the commands from
WORKFLOW's summaries without importing any command module (target: within 2x the version's start)."""

from __future__ import annotations

import subprocess
import sys

from _common import best_time, report

HIS = [sys.executable, "-c", "import sys; from hiscli.cli.main import main; sys.exit(main(sys.argv[1:]))"]


def _run(*args: str) -> None:
    subprocess.run([*HIS, *args], check=True, capture_output=True)


def run() -> list[dict]:
    t_version = best_time(lambda: _run("--version"), repeat=5)
    t_help = best_time(lambda: _run("--help"), repeat=5)
    return [report("his --help", t_help, "his --version", t_version, target=2.0)]


if __name__ == "__main__":
    run()
