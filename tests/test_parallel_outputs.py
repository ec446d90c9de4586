"""Work done in helper processes (MuJoCo renderers, figure drawers) gives the same bytes as in
this process; errors and interruptions in them leave no file and no process behind; the
curves the figures draw keep what a reader can see."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import gljmpa.models as models  # noqa: E402
from gljmpa.app.figure_sets import submit_paper_figures, submit_validation_figures  # noqa: E402
from gljmpa.app.figure_tools import envelope, sampled  # noqa: E402
from gljmpa.app.figure_workers import FigureWriter  # noqa: E402
from gljmpa.planner import PlanOptions, plan  # noqa: E402
from gljmpa.validation.render import render_videos  # noqa: E402
from gljmpa.validation.replay import replay  # noqa: E402
from gljmpa.validation.video_options import RenderOptions  # noqa: E402
from gljmpa.validation.worker_process import WorkerProcess  # noqa: E402

OPTIONS = dict(width=192, height=108, fps=10, speed=1.0, gif_width=96, gif_fps=5)


@pytest.fixture(scope="module")
def replays():
    problem = models.paper_problem(T=1.0)
    rng = np.random.default_rng(11)
    return problem, [replay(problem, rng.normal(scale=0.3, size=problem.s), inverse=name)
                     for name in ("A", "B")]


def _items(problem, replays):
    robot = problem.system.model
    return [(robot.mujoco_model(target=problem.y_d), robot, rp) for rp in replays]


def _render(folder, problem, replays, workers, progress=None):
    return render_videos(_items(problem, replays), folder,
                         RenderOptions(workers=workers, **OPTIONS), progress=progress)


def test_videos_are_the_same_bytes_from_one_and_from_two_renderer_processes(replays, tmp_path):
    problem, rps = replays
    one = _render(tmp_path / "one", problem, rps, 1)
    two = _render(tmp_path / "two", problem, rps, 2)
    assert [p.name for p in one] == ["video_A.mp4", "video_A.gif", "video_B.mp4",
                                     "video_B.gif", "video_grid.mp4"]
    for a, b in zip(one, two, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


@pytest.mark.parametrize("workers", [1, 2])
def test_an_interrupted_render_leaves_no_file_and_no_process(replays, tmp_path, workers):
    problem, rps = replays
    out = tmp_path / "out"
    out.mkdir()
    (out / "video_A.mp4").write_bytes(b"an earlier video")

    def stop(fraction):
        if fraction > 0.3:
            raise KeyboardInterrupt

    before = _children()
    with pytest.raises(KeyboardInterrupt):
        _render(out, problem, rps, workers, progress=stop)
    assert sorted(p.name for p in out.iterdir()) == ["video_A.mp4"]
    assert (out / "video_A.mp4").read_bytes() == b"an earlier video"
    assert _children() == before


def _children() -> set[int]:
    """Live child processes of this one (zombies excluded), from /proc."""
    me, out = os.getpid(), set()
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == me and fields[0] != "Z":
            out.add(int(entry))
    return out


def test_a_helper_error_is_raised_here_and_the_helper_goes_on():
    # The handler default_workers(request) takes no argument: a TypeError in the helper.
    worker = WorkerProcess("gljmpa.app.figure_workers:drawing", "test helper")
    try:
        worker.send("gljmpa.app.figure_workers:default_workers")
        worker.send(("an", "argument"))
        with pytest.raises(RuntimeError, match="test helper: TypeError"):
            worker.answer()
        worker.send(("another",))  # still serving after the error
        with pytest.raises(RuntimeError, match="TypeError"):
            worker.answer()
    finally:
        worker.stop()
    assert worker.process.returncode == 0


def test_a_helper_runs_only_gljmpa_code():
    worker = WorkerProcess("os:system", "test helper")
    try:
        worker.send("echo planted")
        with pytest.raises(RuntimeError, match="exited"):
            worker.answer()
    finally:
        worker.kill()
    assert worker.process.returncode != 0


def test_figures_are_the_same_bytes_from_helpers_and_from_this_process(replays, tmp_path):
    problem, rps = replays
    results = [plan(models.paper_problem(), name, PlanOptions(max_iter=40))
               for name in ("JP", "GLJI_AB")]
    written = {}
    for workers in (1, 2):
        folder = tmp_path / str(workers)
        with FigureWriter(workers) as writer:
            submit_paper_figures(writer, results, models.paper_problem(), folder)
            submit_validation_figures(writer, rps, folder, target=problem.y_d[1:])
            written[workers] = writer.finish()
    assert [p.name for p in written[1]] == [p.name for p in written[2]]
    assert len(written[1]) == 8
    for a, b in zip(written[1], written[2], strict=True):
        assert a.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert a.read_bytes() == b.read_bytes(), a.name


def test_figures_not_finished_are_not_written(tmp_path):
    results = [plan(models.paper_problem(), "JP", PlanOptions(max_iter=5))]
    with pytest.raises(KeyboardInterrupt):
        with FigureWriter(2) as writer:
            submit_paper_figures(writer, results, models.paper_problem(), tmp_path)
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("workers", [0, 17, True, 1.5])
def test_bad_figure_worker_counts(workers):
    with pytest.raises(ValueError, match="figure workers"):
        FigureWriter(workers)


def test_the_envelope_keeps_every_extreme_of_a_jagged_curve():
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 20.0, 20_001)
    y = np.abs(rng.standard_normal(t.size)) * np.exp(t / 5)
    te, ye = envelope(t, y, points=3000)
    assert ye.size <= 3000 + 4
    assert np.all(np.diff(te) > 0)
    index = np.searchsorted(t, te)
    np.testing.assert_array_equal(t[index], te)  # samples of the curve, not new points
    np.testing.assert_array_equal(y[index], ye)
    # The maximum and minimum over every 20-sample window are kept, as a reader sees them.
    k = -(-2 * t.size // 3000)
    full = t.size - t.size % k
    buckets = y[:full].reshape(-1, k)
    assert set(buckets.max(axis=1)) <= set(ye) and set(buckets.min(axis=1)) <= set(ye)
    assert ye.max() == y.max() and ye.min() == y.min()


def test_short_curves_are_drawn_whole():
    t = np.arange(201.0)
    assert envelope(t, t ** 2)[0] is t
    np.testing.assert_array_equal(sampled(201), np.arange(201))


def test_sampled_keeps_both_ends_and_a_bounded_count():
    index = sampled(20_001, points=3000)
    assert index[0] == 0 and index[-1] == 20_000 and index.size <= 3001
    assert np.all(np.diff(index) > 0)
