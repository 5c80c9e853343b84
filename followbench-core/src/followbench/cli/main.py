"""The ``fb`` command line.

Subcommands are imported lazily (``fb --help`` imports no plugin and no simulator).
Every user error (bad name, parameter, file) is a :class:`FollowbenchError`: printed as
one line ``error: ...`` on stderr with exit code 2, never a traceback.
"""

from __future__ import annotations

import importlib
from typing import Any

import click

from followbench import __version__
from followbench.errors import FollowbenchError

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
        except FollowbenchError as exc:
            click.echo(f"error: {exc}", err=True)
            ctx.exit(exc.exit_code)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="followbench")
def cli() -> None:
    """followbench: benchmark robot person-following motion planners.

    \b
    Quick start:
      fb list planners
      fb run --planner myplanner --scenario corridor --seed 0
      fb bench quick --workers 2 && fb report results.sqlite
    """


def main(argv: list[str] | None = None) -> None:
    cli.main(args=argv, prog_name="fb")


if __name__ == "__main__":  # pragma: no cover
    main()
