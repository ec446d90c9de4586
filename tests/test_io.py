"""Atomic writes and the plan archive's error handling."""

from __future__ import annotations

import numpy as np
import pytest

from gljmpa.planner.atomic import atomic_write, write_json
from gljmpa.planner.io import load_plan


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    target = tmp_path / "summary.json"
    write_json(target, {"a": 1})

    def failing(tmp):
        with open(tmp, "w") as fh:
            fh.write("{half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(target, failing)
    assert target.read_text().strip().startswith("{") and '"a": 1' in target.read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]


def test_missing_plan_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_plan(tmp_path / "nope.npz")


def test_truncated_plan_file(tmp_path):
    good = tmp_path / "good.npz"
    np.savez(good, x=np.arange(1000.0))
    bad = tmp_path / "bad.npz"
    bad.write_bytes(good.read_bytes()[:200])
    with pytest.raises(ValueError, match="corrupt or truncated"):
        load_plan(bad)


def test_foreign_npz_is_not_a_plan(tmp_path):
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with pytest.raises(ValueError, match="not a gljmpa plan file"):
        load_plan(other)


def test_text_file_is_not_a_plan(tmp_path):
    other = tmp_path / "plan.npz"
    other.write_text("hello")
    with pytest.raises(ValueError, match="is not a gljmpa plan file .not an NPZ archive"):
        load_plan(other)
