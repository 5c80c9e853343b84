"""``fb evaluate``: tables and JSON for episode logs and real-robot logs; errors."""

from __future__ import annotations

import json
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from followbench.cli.evaluate import evaluate_cmd
from followbench.errors import FollowbenchError, LogFormatError
from followbench.metrics.synthetic import straight_following_log

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "real-robot-log"


class _Fb(click.Group):
    """Stand-in for the lead's ``fb`` group: FollowbenchError -> ``error: msg``, exit 2."""

    def invoke(self, ctx):  # type: ignore[no-untyped-def]
        try:
            return super().invoke(ctx)
        except FollowbenchError as exc:
            click.echo(f"error: {exc}", err=True)
            ctx.exit(exc.exit_code)


@click.group(cls=_Fb)
def fb() -> None:
    pass


fb.add_command(evaluate_cmd)


def run(*args):
    return CliRunner().invoke(fb, ["evaluate", *map(str, args)])


def test_table_for_example_real_log():
    r = run(EXAMPLE / "follow.json")
    assert r.exit_code == 0, r.output
    assert "profile paper, source real, 300 steps, N_min 300" in r.output
    lines = {ln.split()[0]: ln.split() for ln in r.output.splitlines() if ln.strip()}
    assert lines["sr"][1:] == ["100", "%"]
    assert lines["termination"][1] == "completed"
    assert lines["plan_time_mean_ms"][1] == "n/a"
    assert "steps: follow" in r.output


def test_json_for_npz_and_csv(tmp_path):
    p = straight_following_log(20, n_min_steps=20).save(tmp_path / "ep.npz")
    r = run(p, EXAMPLE / "follow.csv", "--json", "--profile", "followbench-v1", "--n-min", "300")
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert [d["log"] for d in data] == [str(p), str(EXAMPLE / "follow.csv")]
    assert data[0]["profile"] == "followbench-v1" and data[0]["constants"]["ratio_denominator"] == "n_max"
    assert data[0]["protocol"]["n_min_steps"] == 300 and data[0]["protocol"]["max_steps"] == 300
    assert data[0]["metrics"]["tvr"] == pytest.approx(100.0 * 20 / 300)
    assert data[1]["source"] == "real" and data[1]["metrics"]["tin_private"] is None
    assert "tin_private" in data[1]["not_available"]


def test_malformed_log_error(tmp_path):
    p = tmp_path / "log.csv"
    p.write_text("t,x,y,theta,v,w,target_x\n0,0,0,0,0,0,0\n")
    r = run(p)
    assert r.exit_code == 2
    assert f"error: {p}: column 'target_y' missing" in r.output


def test_unsupported_type_raises_logformaterror(tmp_path):
    p = tmp_path / "log.txt"
    p.write_text("x")
    r = CliRunner().invoke(evaluate_cmd, [str(p)])
    assert isinstance(r.exception, LogFormatError)
    assert (
        str(r.exception) == f"{p}: unsupported log type '.txt' (expected .npz episode log, or .json / .csv "
        "real-robot log)"
    )


def test_bad_option_values():
    assert run(EXAMPLE / "follow.json", "--profile", "nope").exit_code == 2
    assert run(EXAMPLE / "follow.json", "--n-min", "0").exit_code == 2
