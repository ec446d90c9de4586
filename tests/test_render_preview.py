"""The GIF preview of a rendered video is never larger than the video (issue 24, item 8:
`render --size 320x240` made a 640x480 "preview"). Sizes are read from the files' own headers:
the GIF's logical screen (bytes 6-9, little-endian) and ffmpeg's report of the MP4."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio_ffmpeg  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from test_mjcf_model import load_model  # noqa: E402

import gljmpa.models as models  # noqa: E402
from gljmpa.validation.render import render_replay  # noqa: E402
from gljmpa.validation.replay import replay  # noqa: E402
from gljmpa.validation.video_options import RenderOptions  # noqa: E402


def gif_size(path) -> tuple[int, int]:
    header = path.read_bytes()[:10]
    assert header[:6] == b"GIF89a"
    return int.from_bytes(header[6:8], "little"), int.from_bytes(header[8:10], "little")


@pytest.mark.parametrize("width, height", [(96, 64), (64, 96)])
def test_the_preview_is_no_larger_than_the_video(tmp_path, width, height):
    problem = models.paper_problem(T=0.5)
    rp = replay(problem, np.random.default_rng(3).normal(scale=0.3, size=problem.s),
                inverse="short")
    model = load_model(target=(float(problem.y_d[1]), float(problem.y_d[2])))
    options = RenderOptions(width=width, height=height, fps=4, speed=1.0, gif_fps=2)
    assert options.gif_width > width  # the default preview width, 640, exceeds the video's
    mp4, gif = render_replay(model, models.SRCModel(), rp, tmp_path, options)
    meta = next(imageio_ffmpeg.read_frames(str(mp4)))
    assert tuple(meta["size"]) == (width, height)
    w, h = gif_size(gif)
    assert w <= width and h <= height, (w, h)
    assert abs(w / h - width / height) <= 2 / min(w, h)  # the video's aspect, to a pixel
