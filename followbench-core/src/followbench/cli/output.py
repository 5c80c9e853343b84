"""Output helpers shared by every ``fb`` command: rich tables on a TTY, plain text
otherwise, JSON with ``--json``."""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import click

from followbench.errors import ParamError


def is_tty() -> bool:
    return sys.stdout.isatty()


def _cell(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "n/a"
        return f"{value:.4g}"
    return str(value)


def print_json(data: Any) -> None:
    """Print ``data`` as JSON (NaN/inf become null)."""
    click.echo(json.dumps(_clean(data), indent=2, sort_keys=False))


def _clean(data: Any) -> Any:
    if isinstance(data, float) and not math.isfinite(data):
        return None
    if isinstance(data, Mapping):
        return {str(k): _clean(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [_clean(v) for v in data]
    if hasattr(data, "item") and callable(data.item):
        try:
            return _clean(data.item())
        except (TypeError, ValueError):
            pass
    return data


def print_table(
    rows: Sequence[Mapping[str, Any]], columns: Sequence[str], title: str | None = None, json_mode: bool = False
) -> None:
    """Print ``rows`` (dicts) with the given ``columns``.

    ``--json``: a JSON list of the row dicts (all keys, not only ``columns``).
    On a TTY: a rich table. Otherwise: plain, tab-free aligned text that is easy to grep.
    """
    if json_mode:
        print_json(list(rows))
        return
    if is_tty():
        from rich.console import Console
        from rich.table import Table

        table = Table(title=title)
        for c in columns:
            table.add_column(c)
        for r in rows:
            table.add_row(*(_cell(r.get(c)) for c in columns))
        Console().print(table)
        return
    cells = [[_cell(r.get(c)) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    if title:
        click.echo(title)
    click.echo("  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)).rstrip())
    for row in cells:
        click.echo("  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)).rstrip())


def _why(exc: OSError) -> str:
    return str(exc.strerror or exc)


def ensure_dir(path: str | os.PathLike[str], what: str) -> Path:
    """Create the output folder ``path`` (and its parents) now and check that files can be
    written in it, so that a run fails before it computes anything; a one-line
    :class:`~followbench.errors.ParamError` naming ``what`` (e.g. ``--out``) otherwise."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ParamError(f"{what} {path}: exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParamError(f"{what} {path}: cannot create the folder ({_why(exc)})") from None
    try:
        with tempfile.NamedTemporaryFile(dir=p, prefix=".fb-write-test-"):
            pass
    except OSError as exc:
        raise ParamError(f"{what} {path}: cannot write in this folder ({_why(exc)})") from None
    return p


def ensure_parent(path: str | os.PathLike[str], what: str) -> Path:
    """An output file: its folder is created and writable, the path is not a folder."""
    p = Path(path)
    if p.is_dir():
        raise ParamError(f"{what} {path}: is a folder, expected a file name")
    if p.exists() and not os.access(p, os.W_OK):
        raise ParamError(f"{what} {path}: exists and is read-only")
    parent = p.parent if str(p.parent) else Path(".")
    for up in (parent, *parent.parents):
        if up.exists():
            if not up.is_dir():
                raise ParamError(f"{what} {path}: {up} is a file, not a folder")
            break
    ensure_dir(parent, what)
    return p
