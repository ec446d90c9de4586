"""One run per output folder, and what is said when ``--out`` cannot be made (issue 24, items 7
and 8)."""

from __future__ import annotations

import json
import subprocess
import sys

from cli_checks import one_error_line

from gljmpa.app.cli import main

#: The quick plan: the paper's problem over T = 2 s.
QUICK = ["--inverse", "GLJI_AB", "--horizon", "2", "--quiet", "--no-figures"]
#: Another process holding the folder as a gljmpa run does, until its stdin closes.
HOLDER = ("import sys; from gljmpa.app.outputs import prepare_output_folder; "
          "prepare_output_folder(sys.argv[1]); print('locked', flush=True); sys.stdin.read()")


def test_a_folder_in_use_by_another_run_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.json").write_text('{"run_id": "the other run"}\n')
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        code = main(["plan", *QUICK, "--target", "0", "0.5", "0.1", "--out", str(out)])
        err = one_error_line(capsys.readouterr().err)
    finally:
        holder.stdin.close()
        holder.wait(30)
    assert code == 2
    assert f"--out {str(out)!r} is in use by another gljmpa run (pid {holder.pid})" in err
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json"], "the refused run wrote"
    assert json.loads((out / "manifest.json").read_text()) == {"run_id": "the other run"}
    # the holder gone, the folder is free again (the kernel dropped its lock)
    code = main(["plan", *QUICK, "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert json.loads((out / "manifest.json").read_text())["files"] == [
        "summary.json", "plan_GLJI_AB.npz"]


def test_runs_one_after_another_in_one_process_share_a_folder(tmp_path, capsys):
    """The lock is released when a command returns (main called twice, as a host would)."""
    out = tmp_path / "out"
    assert main(["plan", *QUICK, "--out", str(out)]) == 0
    assert main(["plan", *QUICK, "--out", str(out)]) == 0, capsys.readouterr().err


def test_a_dangling_out_symlink_is_named_so(tmp_path, capsys):
    link = tmp_path / "results"
    link.symlink_to(tmp_path / "gone" / "away")
    code = main(["plan", *QUICK, "--out", str(link)])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2
    assert "a symbolic link to" in err and "which does not exist" in err and str(link) in err
    assert "is a file" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]


def test_a_file_on_the_out_path_is_named(tmp_path, capsys):
    blocker = tmp_path / "notes"
    blocker.write_text("")
    code = main(["plan", *QUICK, "--out", str(blocker / "run" / "x")])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2
    assert f"a part of its path is a file ({str(blocker)!r})" in err
