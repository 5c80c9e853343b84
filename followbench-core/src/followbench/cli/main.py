"""The ``fb`` command line.

Subcommands are imported lazily (``fb --help`` imports no plugin and no simulator).
Every user error (bad name, parameter, file) is a :class:`FollowbenchError`: printed as
one line ``error: ...`` on stderr with exit code 2, never a traceback. Exit codes:

==== =====================================================================================
0    success
1    ``fb run``: the episode ended in ``planner_error`` or ``timeout`` (the error is printed)
2    bad input: a name, parameter, file, suite, log or store (one line ``error: ...``);
     an ``OSError`` on a path the user gave (one line naming the file)
3    an internal error (a bug in followbench or in a plugin): one line, then the traceback
     with ``FB_TRACEBACK=1`` or ``fb --traceback``
130  interrupted (Ctrl-C); 143: terminated (SIGTERM); stored results are kept
==== =====================================================================================

``FB_TRACEBACK=1`` (or ``fb --traceback ...``) prints the full traceback of any error
before its one-line message.
"""

from __future__ import annotations

import importlib
import os
import sys
import traceback
from typing import Any

import click

from followbench import __version__
from followbench.errors import FollowbenchError
from followbench.guard import Terminated, install_cli_signal_handlers

#: Exit code of an internal error (a bug, not the user's input).
INTERNAL_ERROR = 3

# name -> ("module:attr", short help). Short help is kept here so that `fb --help`
# does not import the subcommand modules.
_COMMANDS: dict[str, tuple[str, str]] = {
    "list": ("followbench.cli.commands:list_cmd", "List planners, scenarios, metrics, crowd models or plugins."),
    "run": ("followbench.cli.commands:run_cmd", "Run one episode and print its metrics."),
    "show": ("followbench.cli.commands:show_cmd", "Draw a scenario instance to a PNG."),
    "doctor": ("followbench.cli.commands:doctor_cmd", "Versions of core and plugins; optional dependencies."),
    "evaluate": ("followbench.cli.evaluate:evaluate_cmd", "Compute metrics of episode logs (sim or real robot)."),
    "render": ("followbench.cli.commands:render_cmd", "Render an episode log to PNG, GIF or MP4."),
    "bench": ("followbench.cli.bench:bench_cmd", "Run a benchmark suite into a resumable results store."),
    "report": ("followbench.cli.bench:report_cmd", "Tables, figures and an HTML page from a results store."),
    "export": ("followbench.cli.bench:export_cmd", "Export a results store to CSV or Parquet."),
}


class LazyGroup(click.Group):
    """A group whose subcommands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(_COMMANDS)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        # `fb --help` lists the short help kept above: no subcommand module is imported.
        rows = [(name, help_) for name, (_, help_) in sorted(_COMMANDS.items())]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        spec = _COMMANDS.get(cmd_name)
        if spec is None:
            return None
        module, _, attr = spec[0].partition(":")
        try:
            return getattr(importlib.import_module(module), attr)  # type: ignore[no-any-return]
        except (ImportError, AttributeError) as exc:
            reason = f"{type(exc).__name__}: {exc}"

            @click.command(cmd_name, help=spec[1], short_help=spec[1])
            def unavailable() -> None:
                raise FollowbenchError(f"'fb {cmd_name}' is not available in this installation ({reason})")

            return unavailable

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except (click.exceptions.ClickException, click.exceptions.Exit, click.exceptions.Abort):
            raise
        except FollowbenchError as exc:
            _fail(ctx, exc, _one_line(str(exc)), exc.exit_code)
        except OSError as exc:  # a path the user gave: unreadable, unwritable, full disk
            where = f"{exc.filename}: " if exc.filename else ""
            _fail(ctx, exc, f"{where}{exc.strerror or exc}", 2)
        except KeyboardInterrupt as exc:
            _fail(ctx, exc, "interrupted", 130)
        except Terminated as exc:
            _fail(ctx, exc, "terminated (SIGTERM)", 143)
        except Exception as exc:
            text = _one_line(f"{type(exc).__name__}: {exc}")
            hint = "" if _traceback_wanted(ctx) else "; run with FB_TRACEBACK=1 (or fb --traceback) for the traceback"
            _fail(ctx, exc, f"internal error: {text} (a bug in followbench or a plugin{hint})", INTERNAL_ERROR)


def _one_line(text: str, limit: int = 1000) -> str:
    line = " ".join(text.split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _traceback_wanted(ctx: click.Context) -> bool:
    return bool(ctx.meta.get("fb_traceback")) or os.environ.get("FB_TRACEBACK", "") not in ("", "0")


def _fail(ctx: click.Context, exc: BaseException, message: str, code: int) -> None:
    if _traceback_wanted(ctx):
        traceback.print_exception(exc, file=sys.stderr)
    click.echo(f"error: {message}" if code not in (130, 143) else message, err=True)
    ctx.exit(code)


def _set_traceback(ctx: click.Context, param: click.Parameter, value: bool) -> bool:
    ctx.meta["fb_traceback"] = value
    return value


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="followbench")
@click.option(
    "--traceback",
    is_flag=True,
    expose_value=False,
    is_eager=True,
    callback=_set_traceback,
    help="Print the full traceback of an error (also FB_TRACEBACK=1).",
)
def cli() -> None:
    """followbench: benchmark robot person-following motion planners.

    \b
    Quick start:
      fb list planners
      fb run --planner myplanner --scenario corridor --seed 0
      fb bench quick --workers 2 && fb report results.sqlite
    """


def main(argv: list[str] | None = None) -> None:
    install_cli_signal_handlers()
    cli.main(args=argv, prog_name="fb")


if __name__ == "__main__":  # pragma: no cover
    main()
