"""The kernel cache runs no code another user could plant (planner/kernel_cache.py).

Each case runs the toy model of tests/test_kernels.py in a fresh process; a planted file that
ran would create a marker file, so its absence shows it did not run.
"""

from __future__ import annotations

import importlib.util
import json
import os
import stat
import subprocess
import sys

import numpy as np
import pytest
from test_kernels import MODEL, SCRIPT, _rk_reference

MARKER_CODE = "open({marker!r}, 'w').write('planted code ran')\n"


def _run(tmp_path, cache, *, env=None) -> tuple[dict, str]:
    (tmp_path / "toymodel.py").write_text(MODEL.format(rate=1.0))
    done = subprocess.run([sys.executable, "-c", SCRIPT], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300,
                          env=dict(os.environ, GLJMPA_CACHE_DIR=str(cache), **(env or {})))
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1]), done.stderr


def test_a_new_cache_folder_is_private(tmp_path):
    cache = tmp_path / "cache"
    result, _ = _run(tmp_path, cache)
    assert result["file"] is not None and result["file"].startswith(str(cache))
    for folder in (cache, cache / "__pycache__"):
        assert stat.S_IMODE(folder.stat().st_mode) == 0o700


@pytest.mark.parametrize("mode", [0o775, 0o757])  # group-, other-writable
def test_a_folder_others_can_write_is_not_used(tmp_path, mode):
    cache = tmp_path / "cache"
    cache.mkdir()
    marker = tmp_path / "marker"
    first, _ = _run(tmp_path, tmp_path / "private")  # learn the kernel's file name
    planted = cache / os.path.basename(first["file"])
    planted.write_text(MARKER_CODE.format(marker=str(marker)))
    cache.chmod(mode)
    result, err = _run(tmp_path, cache)
    assert result["file"] is None  # compiled in memory
    assert "does not use the kernel cache" in err and "writable by others" in err
    assert not marker.exists()
    np.testing.assert_allclose(result["x_T"], _rk_reference(1.0), atol=1e-9)


def test_a_pycache_others_can_write_is_not_used(tmp_path):
    cache = tmp_path / "cache"
    _run(tmp_path, cache)
    (cache / "__pycache__").chmod(0o777)
    result, err = _run(tmp_path, cache)
    assert result["file"] is None and "__pycache__" in err


@pytest.mark.skipif(os.geteuid() != 0, reason="giving a folder to another user needs root")
def test_a_folder_owned_by_another_user_is_not_used(tmp_path):
    cache = tmp_path / "cache"
    cache.mkdir(mode=0o700)
    os.chown(cache, 65534, 65534)
    result, err = _run(tmp_path, cache)
    assert result["file"] is None and "is owned by uid 65534" in err


def test_a_planted_bytecode_file_with_a_matching_header_is_not_used(tmp_path):
    """Python's import system would run a .pyc whose header matches the source's mtime and
    size; the kernel's source text is compiled directly instead."""
    cache = tmp_path / "cache"
    first, _ = _run(tmp_path, cache)
    source = first["file"]
    marker = tmp_path / "marker"
    code = compile(MARKER_CODE.format(marker=str(marker)), source, "exec")
    info = os.stat(source)
    from importlib._bootstrap_external import _code_to_timestamp_pyc

    pyc = importlib.util.cache_from_source(source)
    with open(pyc, "wb") as fh:
        fh.write(_code_to_timestamp_pyc(code, info.st_mtime, info.st_size))
    second, _ = _run(tmp_path, cache)
    assert not marker.exists()
    assert second["file"] == source and second["x_T"] == first["x_T"]


def test_a_symbolic_link_planted_at_the_kernel_path_is_replaced_not_written_through(tmp_path):
    cache = tmp_path / "cache"
    first, _ = _run(tmp_path, cache)
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    os.unlink(first["file"])
    os.symlink(victim, first["file"])
    second, _ = _run(tmp_path, cache)
    assert victim.read_text() == "keep me"
    assert not os.path.islink(first["file"]) and second["file"] == first["file"]


@pytest.mark.skipif(os.geteuid() != 0, reason="giving a folder to another user needs root")
def test_nothing_is_created_in_a_refused_folder(tmp_path):
    """Another user's world-writable folder (a shared /tmp-like one): refused, and neither
    gljmpa nor numba makes ``__pycache__`` or a kernel file in it."""
    cache = tmp_path / "cache"
    cache.mkdir()
    os.chown(cache, 65534, 65534)
    cache.chmod(0o777)
    result, err = _run(tmp_path, cache)
    assert result["file"] is None and "does not use the kernel cache" in err
    assert list(cache.iterdir()) == []


def test_a_cache_path_that_is_a_file_is_named_so(tmp_path):
    cache = tmp_path / "cache"
    cache.write_text("not a folder")
    result, err = _run(tmp_path, cache)
    assert result["file"] is None
    assert "is a file, not a folder" in err and "File exists" not in err
    assert cache.read_text() == "not a folder"
