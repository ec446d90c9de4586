"""Checks and fixtures the command-line tests share: the one-line error bad input must give,
and NPZ archives rewritten with members replaced (or added, to plant foreign ones)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def one_error_line(err: str) -> str:
    """The single ``gljmpa: error:`` line bad input must give on stderr."""
    assert err.startswith("gljmpa: error: "), err
    assert err.count("\n") == 1 and err.endswith("\n"), err
    return err


def rewrite(src: Path, dst: Path, *, new_members: bool = False, **changes) -> Path:
    """A copy of the NPZ archive ``src`` with members replaced; ``new_members`` allows members
    the archive does not have."""
    with np.load(src, allow_pickle=False) as archive:
        arrays = {key: archive[key] for key in archive.files}
    if not new_members:
        assert set(changes) <= set(arrays)
    arrays.update(changes)
    np.savez_compressed(dst, **arrays)
    return dst


def default_sigint() -> None:
    """``preexec_fn`` for a child the test interrupts with SIGINT: the default disposition, so
    that Python installs its KeyboardInterrupt handler even when the test run itself was started
    with SIGINT ignored (a background job of a non-interactive shell, nohup-style harnesses)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
