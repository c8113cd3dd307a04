"""`his`: the command-line entry point.  Commands are listed in workflow order."""

from __future__ import annotations

import logging
import sys
import warnings

import click

from hiscli import __version__
from hiscli.errors import InputError

# subcommand -> (module, what it does), in workflow order; a module is imported only when its command runs
# (or its own --help is asked for), so `his --help` lists the commands without importing any of them
WORKFLOW = {
    "check-config": ("check_config", "Validate a rig or vehicle config and print it resolved in SI."),
    "predict": ("predict", "Modes (ω_n, ζ) and transmissibilities of a setup or vehicle."),
    "simulate": ("simulate", "A free-decay, stepped-sine or broadband virtual-rig recording."),
    "import": ("import_", "Acquisition files (CSV, TDMS, UFF-58, MDF4) into a recording."),
    "fit-free": ("fit_free", "Free decays: bounce and roll ω_n, ζ; Theory 1 (k_v); Table 3."),
    "fit-forced": ("fit_forced", "Transmissibilities; Theory 2 (Eq. 8 fit of k_v); Table 4."),
    "diagnose": ("diagnose", "What the model misses: the effect named, the held-out gap."),
    "report": ("report", "Every output folder in one HTML page and a Markdown twin."),
    "study": ("study", "Design maps, Monte Carlo and campaigns over config keys."),
    "ride": ("ride", "Ride on an ISO 8608 road, with the HIS and without."),
}


def _available(module: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(f"hiscli.cli.{module}") is not None


class WorkflowGroup(click.Group):
    """Lists the subcommands in workflow order and imports each one lazily (click's LazyGroup pattern)."""

    def list_commands(self, ctx):
        return [name for name, (mod, _) in WORKFLOW.items() if _available(mod)]

    def get_command(self, ctx, name):
        mod = WORKFLOW.get(name, (None,))[0]
        if mod is None or not _available(mod):
            return None
        import importlib

        return importlib.import_module(f"hiscli.cli.{mod}").command

    def format_commands(self, ctx, formatter):
        """The command list from WORKFLOW's summaries, importing no command module."""
        rows = [(name, WORKFLOW[name][1]) for name in self.list_commands(ctx)]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows, col_max=14)


@click.group(cls=WorkflowGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "--version", prog_name="his")
@click.option("-v", "--verbose", count=True, help="More log output on stderr (-vv for debug).")
@click.option("-q", "--quiet", count=True, help="Less output on stderr.")
def cli(verbose: int, quiet: int) -> None:
    """Analyse half-car HIS rig experiments: from recordings to a validated model.

    \b
    Workflow:
      his check-config configs/uts-halfcar.yaml
      his predict configs/uts-halfcar.yaml --mass-config 4 --pressure "20 bar"
      his simulate ...   his fit-free ...   his fit-forced ...   his diagnose ...
    """
    level = logging.WARNING - 10 * verbose + 10 * quiet
    logging.basicConfig(level=max(logging.DEBUG, min(level, logging.CRITICAL)), stream=sys.stderr,
                        format="%(levelname)s: %(message)s")
    logging.getLogger("matplotlib").setLevel(logging.WARNING)


def _one_line(text: str) -> str:
    """Every line break str.splitlines knows (\\x1c, \\u2028, ...) becomes a space: one line on stderr."""
    return " ".join(text.splitlines())


def main(argv: list[str] | None = None) -> int:
    """Run `his`; bad input exits 2 with one line on stderr, internal errors exit 1."""
    from hiscli.output import provenance

    provenance.COMMAND_LINE = ["his", *(sys.argv[1:] if argv is None else argv)]
    with warnings.catch_warnings():
        # numerical warnings (overflow in extreme inputs) go to the debug log, never raw onto stderr
        warnings.showwarning = _log_warning
        return _run(argv)


def _log_warning(message, category, filename, lineno, file=None, line=None) -> None:
    logging.getLogger("py.warnings").debug("%s:%s: %s: %s", filename, lineno, category.__name__, message)


def _run(argv: list[str] | None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    try:
        cli.main(args=args or ["--help"], prog_name="his", standalone_mode=False)  # `his` alone: the help
    except InputError as exc:
        click.echo(f"his: error: {_one_line(str(exc))}", err=True)
        for line in exc.details:  # further problems of the same input, one per line
            click.echo(f"  {_one_line(line)}", err=True)
        return 2
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.exceptions.Abort:  # click turns Ctrl-C into Abort
        click.echo("his: interrupted", err=True)
        return 130
    except click.ClickException as exc:
        msg = _one_line(exc.format_message())
        click.echo(f"his: error: {msg}", err=True)
        return 2 if isinstance(exc, click.UsageError) or exc.exit_code == 2 else exc.exit_code
    except KeyboardInterrupt:
        click.echo("his: interrupted", err=True)
        return 130
    except Exception as exc:  # an internal error: one line, the traceback only with -vv
        if logging.getLogger().getEffectiveLevel() <= logging.DEBUG:
            raise
        click.echo(f"his: internal error: {type(exc).__name__}: {_one_line(str(exc))}", err=True)
        return 1
    return 0


def entry() -> None:
    sys.exit(main())
