"""Video settings of `gljmpa render`, checked before any rendering starts."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class RenderOptions:
    """Video settings; validated on construction, before any rendering."""

    width: int = 1280  # frame width [px], even
    height: int = 720  # frame height [px], even
    fps: float = 30.0  # frames per second of the video, > 0
    speed: float = 2.0  # time-lapse factor: simulated seconds per video second, > 0
    gif_width: int = 640  # width of the GIF preview [px] (height keeps the aspect)
    gif_fps: float = 10.0  # frame rate of the GIF preview, > 0
    max_frames: int = 100_000  # frames a video may have at most
    workers: int | None = None  # renderer processes; None: one per core; 1: in this process

    def frame_count(self, duration: float) -> int:
        """Frames of a video of ``duration`` simulated seconds; ValueError above max_frames."""
        count = int(math.floor(duration * self.fps / self.speed + 1e-9)) + 1
        if count > self.max_frames:
            raise ValueError(f"a video of {duration:g} simulated seconds at {self.fps:g} fps "
                             f"and speed {self.speed:g} has {count:.3g} frames, above the limit "
                             f"of {self.max_frames} (--max-frames raises it)")
        return count

    def __post_init__(self) -> None:
        if self.workers is not None and (isinstance(self.workers, bool) or not isinstance(
                self.workers, int) or not 1 <= self.workers <= 64):
            raise ValueError(f"workers must be an integer from 1 to 64, got {self.workers!r}")
        if isinstance(self.max_frames, bool) or not isinstance(self.max_frames, int) or (
                self.max_frames < 1):
            raise ValueError(f"max_frames must be an integer >= 1, got {self.max_frames!r}")
        for name in ("width", "height", "gif_width"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 16:
                raise ValueError(f"{name} must be an integer >= 16, got {value!r}")
            if value % 2:
                raise ValueError(f"{name} must be even (H.264 yuv420p), got {value}")
        for name in ("fps", "speed", "gif_fps"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")


def parse_size(text: str) -> tuple[int, int]:
    """'1280x720' → (1280, 720); ValueError naming the expected form otherwise."""
    match = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not match:
        raise ValueError(f"size must be WxH, e.g. 1280x720, got {text!r}")
    return int(match.group(1)), int(match.group(2))
