"""``followbench.replay.render_log`` / ``fb render``: PNG frames and GIF replays of toy episodes."""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from followbench.bench.jobs import make_job, run_job
from followbench.cli.main import cli
from followbench.episode import EpisodeLog
from followbench.errors import FollowbenchError, ParamError
from followbench.plugins import registry as registry_mod
from followbench.replay import _Scene, default_stride, frame_steps, render_log

from .test_sweep import install_toy


@pytest.fixture(scope="module")
def log_path(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    tmp = tmp_path_factory.mktemp("replay")
    mp = pytest.MonkeyPatch()
    install_toy(tmp / "site", mp)
    try:
        row = run_job(make_job("chaser", "toy", 2, scenario_params={"humans": 2}), log_dir=tmp / "logs")
        yield Path(row["log_path"])
    finally:
        mp.undo()
        registry_mod.reset_registry()


def test_png_frame_default_last_and_given_step(log_path: Path, tmp_path: Path) -> None:
    log = EpisodeLog.load(log_path)
    last = render_log(log, tmp_path / "last.png")
    mid = render_log(log, tmp_path / "mid.png", step=5)
    a, b = np.asarray(Image.open(last)), np.asarray(Image.open(mid))
    assert a.shape == b.shape and a.shape[1] == 960 and a.shape[0] % 16 == 0
    assert not np.array_equal(a, b)  # the robot moved
    red = (a[..., 0] > 200) & (a[..., 1] < 90) & (a[..., 2] < 90)
    assert red.sum() > 50  # LiDAR hits / planned path are drawn


def test_gif_frames_stride_and_final_state(log_path: Path, tmp_path: Path) -> None:
    log = EpisodeLog.load(log_path)
    out = render_log(log, tmp_path / "ep.gif", stride=7, fps=12)
    with Image.open(out) as im:
        n = im.n_frames
        assert 80 <= im.info["duration"] <= 90  # GIF stores centiseconds
    expected = len(range(0, log.n_samples, 7)) + (0 if (log.n_samples - 1) % 7 == 0 else 1)
    assert n == expected


def test_log_without_world_still_renders(log_path: Path, tmp_path: Path) -> None:
    log = EpisodeLog.load(log_path)
    log.header.pop("world")
    assert render_log(log, tmp_path / "bare.png").stat().st_size > 5000


def test_errors(log_path: Path, tmp_path: Path) -> None:
    log = EpisodeLog.load(log_path)
    with pytest.raises(ParamError, match=r"must end in .png, .gif or .mp4"):
        render_log(log, tmp_path / "x.avi")
    with pytest.raises(ParamError, match=rf"step must be in \[0, {log.n_samples - 1}\]"):
        render_log(log, tmp_path / "x.png", step=10_000)
    if importlib.util.find_spec("imageio_ffmpeg") is None:
        with pytest.raises(FollowbenchError, match=r"MP4 replays need imageio and imageio-ffmpeg"):
            render_log(log, tmp_path / "x.mp4")
    else:
        assert render_log(log, tmp_path / "x.mp4", stride=10).stat().st_size > 1000


def test_fb_render_cli(log_path: Path, tmp_path: Path) -> None:
    res = CliRunner().invoke(cli, ["render", str(log_path), "--out", str(tmp_path / "r.gif"), "--stride", "10"])
    assert res.exit_code == 0, res.output
    n = len(frame_steps(EpisodeLog.load(log_path).n_samples, 10))
    assert f"r.gif: {n} frames (every 10th step, {n / 10:.1f} s at 10 fps, 10x real time)" in res.output
    assert " kB, in " in res.output or " MB, in " in res.output
    with Image.open(tmp_path / "r.gif") as im:
        assert im.n_frames == n


def test_fb_render_default_output_beside_the_log(log_path: Path, tmp_path: Path) -> None:
    log = tmp_path / "ep.npz"
    log.write_bytes(log_path.read_bytes())
    res = CliRunner().invoke(cli, ["render", str(log), "--step", "3"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "ep.png").is_file() and "(step 3 of " in res.output
    res = CliRunner().invoke(cli, ["render", str(log), "--step", "3", "--out", str(tmp_path / "x.gif")])
    assert res.exit_code == 2 and "--step draws one frame: give a .png --out" in res.output


def test_default_stride_and_frames() -> None:
    assert default_stride(727) == 2 and default_stride(800) == 2 and default_stride(801) == 3
    assert frame_steps(727, 2)[-3:] == [722, 724, 726] and len(frame_steps(727, 2)) == 364
    assert frame_steps(10, 4) == [0, 4, 8, 9]
    assert len(frame_steps(5000, default_stride(5000))) <= 401


def test_reused_artists_leave_nothing_behind(log_path: Path) -> None:
    """A frame drawn after others (artists moved, not redrawn) is the frame a fresh scene draws."""
    log = EpisodeLog.load(log_path)
    scene = _Scene(log)
    last = log.n_samples - 1
    for k in (0, last, 3, last // 2):
        scene.frame(k)
    for k in (2, last):
        assert np.array_equal(scene.frame(k), _Scene(log).frame(k))
    assert not np.array_equal(scene.frame(2), scene.frame(last))


def test_gif_frames_are_the_drawn_frames(log_path: Path, tmp_path: Path) -> None:
    """One palette for the replay and transparent unchanged pixels: each decoded GIF frame is
    the drawn frame, up to the palette's colour error."""
    log = EpisodeLog.load(log_path)
    out = render_log(log, tmp_path / "ep.gif", stride=5)
    ks = frame_steps(log.n_samples, 5)
    scene = _Scene(log)
    with Image.open(out) as im:
        for i in (1, len(ks) // 2, len(ks) - 1):
            im.seek(i)
            got = np.asarray(im.convert("RGB"), dtype=int)
            want = scene.frame(ks[i]).astype(int)
            assert np.abs(got - want).mean() < 2.0  # mean error per channel, of 255
            assert np.percentile(np.abs(got - want).max(axis=-1), 99) < 40


def test_arrow_path_is_fancy_arrows_outline() -> None:
    """The vectorised velocity arrows have exactly matplotlib's FancyArrow outline."""
    from matplotlib.patches import FancyArrow

    from followbench.sim.render import arrow_path

    xy = np.array([[1.0, 2.0], [0.0, 0.0], [3.0, 1.0], [5.0, 5.0]])
    d = np.array([[0.5, 0.3], [-1.2, 0.1], [0.05, 0.1], [0.0, 0.0]])  # the last has no length: left out
    verts = arrow_path(xy, d, width=0.02, head_width=0.15).vertices.reshape(3, 9, 2)
    for i in range(3):
        fa = FancyArrow(*xy[i], *d[i], width=0.02, head_width=0.15, length_includes_head=True)
        np.testing.assert_allclose(verts[i, :8], fa.get_path().vertices, atol=1e-12)
    assert len(arrow_path(xy[3:], d[3:], width=0.02, head_width=0.15).vertices) == 0
