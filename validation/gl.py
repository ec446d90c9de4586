"""Headless OpenGL for MuJoCo's offscreen renderer: EGL by default, OSMesa as the fallback.

MuJoCo reads ``MUJOCO_GL`` when it is first imported, so the backend is chosen before that: the
user's ``MUJOCO_GL`` if set, else the first of EGL, OSMesa that can create a context (probed in
a subprocess, so a failing driver cannot take this process down).
"""

from __future__ import annotations

import os
import subprocess
import sys

BACKENDS = ("egl", "osmesa")
_PROBE = "import mujoco; c = mujoco.GLContext(16, 16); c.make_current(); c.free()"

INSTALL_HINT = ("no headless OpenGL for MuJoCo: install Mesa's EGL (Debian/Ubuntu: apt-get install "
                "libegl1 libgl1-mesa-dri) or OSMesa (apt-get install libosmesa6), or set MUJOCO_GL "
                "to a backend that works here")


def _works(backend: str) -> bool:
    env = dict(os.environ, MUJOCO_GL=backend)
    if backend == "osmesa":
        env.setdefault("PYOPENGL_PLATFORM", "osmesa")
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                              timeout=60)
    except subprocess.TimeoutExpired:
        return False
    return proc.returncode == 0


def select_backend() -> str:
    """Set and return ``MUJOCO_GL``; raise ``RuntimeError`` saying what to install if none works.

    A ``MUJOCO_GL`` the user set is probed too, so that a backend missing here (say
    ``osmesa`` without libOSMesa) is reported with what to install before any work starts.
    Must run before ``mujoco`` is imported to have an effect; if it already was, the backend
    it was imported with is kept.
    """
    chosen = os.environ.get("MUJOCO_GL")
    if chosen:
        if chosen.lower() in BACKENDS and not _works(chosen.lower()):
            raise RuntimeError(f"MUJOCO_GL={chosen} does not work here: {INSTALL_HINT}")
        return chosen
    if "mujoco" in sys.modules:  # too late to choose; MuJoCo picked its default
        return os.environ.get("MUJOCO_GL", "")
    for backend in BACKENDS:
        if _works(backend):
            os.environ["MUJOCO_GL"] = backend
            if backend == "osmesa":
                os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
            return backend
    raise RuntimeError(INSTALL_HINT)
