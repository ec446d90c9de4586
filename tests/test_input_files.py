"""Files read from disk (issue 24, items 7, 5 and 8): one bounded reader for every input file,
an MJCF's includes and assets read from its own folder only and stored in the plan, plan files
that name files outside them refused without opening anything, ``.npy`` headers checked before
allocating, and the replay time step a plan carries from its robot's example.

A file nobody may open is a *sentinel*: a FIFO with a thread waiting to write to it, so that an
open for reading (what MuJoCo does with a file it includes) is seen, without hanging anyone.
"""

from __future__ import annotations

import io
import json
import os
import resource
import subprocess
import sys
import threading
import time
import tomllib
import zipfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from cli_checks import one_error_line, rewrite  # noqa: E402

from gljmpa.app.cli import main  # noqa: E402
from gljmpa.models.mjcf_example import model_path  # noqa: E402
from gljmpa.models.mjcf_robot import MJCFRobot  # noqa: E402
from gljmpa.studies.spec import StudyFileError, load_study  # noqa: E402
from gljmpa.validation.plan_file import load_plan_file  # noqa: E402

#: A tetrahedron in OBJ: 4 vertices (what MuJoCo must count in the compiled mesh).
TETRAHEDRON = "v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
#: A decoy of 5 vertices, put where MuJoCo would look if it read the current folder.
DECOY = TETRAHEDRON.replace("f 1 3 2", "v 0.1 0.1 0.1\nf 1 3 2\nf 2 5 3")
#: A quick plan of the SRC-type MJCF robot below.
QUICK = ["--ee-site", "end_effector", "--target", "0", "0.6", "0", "--x0", "0", "0", "0.3927",
         "--inverse", "GLJI_AB", "--horizon", "2", "--quiet", "--no-figures"]
#: Address space a command-line child may use: today's unbounded reads die under it.
MEMORY_CAP = 4 * 2**30


class Sentinel:
    """A FIFO at ``path`` and a thread blocked opening it for writing: it returns when anyone
    opens the FIFO for reading, which :meth:`was_opened` then reports."""

    def __init__(self, path: Path):
        os.mkfifo(path)
        self.path = path
        self._opened = threading.Event()
        self._thread = threading.Thread(target=self._wait, daemon=True)
        self._thread.start()

    def _wait(self) -> None:
        fd = os.open(self.path, os.O_WRONLY)
        self._opened.set()
        os.close(fd)

    def was_opened(self) -> bool:
        seen = self._opened.is_set()
        fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK)  # releases the waiting thread
        self._thread.join(10)
        os.close(fd)
        return seen


def robot_folder(folder: Path, *, include: str = "parts.xml", mesh: str = "tet.obj") -> Path:
    """The shipped SRC MJCF, its assets moved to an included file (``include``) that also
    declares a mesh (``mesh``, in the folder's ``meshes/``, ``<compiler meshdir>``), a massless
    visual geom of that mesh on the base: robot.xml in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    src = model_path("src").read_text()
    start, end = src.index("  <asset>"), src.index("</asset>") + len("</asset>")
    asset = src[start:end]
    base = '<geom name="base" type="box"'
    assert src.count(base) == 1
    xml = (src[:start] + f'  <compiler meshdir="meshes"/>\n  <include file="{include}"/>'
           + src[end:]).replace(base, '<geom type="mesh" mesh="tet" mass="0"/>' + base)
    (folder / "robot.xml").write_text(xml)
    if not include.startswith(("/", "..")):
        (folder / include).write_text("<mujoco>\n" + asset.replace(
            "</asset>", f'  <mesh name="tet" file="{mesh}"/>\n  </asset>') + "\n</mujoco>\n")
    (folder / "meshes").mkdir(exist_ok=True)
    (folder / "meshes" / "tet.obj").write_text(TETRAHEDRON)
    return folder / "robot.xml"


def cli(*argv: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    """``gljmpa ARGV`` in a child with :data:`MEMORY_CAP` of address space."""
    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_CAP, MEMORY_CAP))

    return subprocess.run([sys.executable, "-m", "gljmpa", *argv], cwd=cwd, text=True,
                          capture_output=True, timeout=timeout, preexec_fn=cap)


@pytest.fixture(scope="module")
def mjcf_plan(tmp_path_factory):
    """A plan (plan_GLJI_AB.npz) of the robot of :func:`robot_folder`, planned from another
    folder; the model folder is deleted afterwards (the plan must carry all of it)."""
    root = tmp_path_factory.mktemp("mjcf_plan")
    xml = robot_folder(root / "model")
    elsewhere = root / "elsewhere"
    elsewhere.mkdir()
    here = Path.cwd()
    os.chdir(elsewhere)
    try:
        code = main(["plan", "--model", str(xml), *QUICK, "--out", str(root / "out")])
    finally:
        os.chdir(here)
    assert code in (0, 1)
    for path in sorted((root / "model").rglob("*"), reverse=True):
        path.rmdir() if path.is_dir() else path.unlink()
    return root / "out" / "plan_GLJI_AB.npz"


def with_robot_xml(plan: Path, dst: Path, change) -> Path:
    """A copy of ``plan`` whose stored robot MJCF is ``change(xml)``."""
    with np.load(plan, allow_pickle=False) as archive:
        problem = json.loads(str(archive["problem"]))
    problem["model"]["xml"] = change(problem["model"]["xml"])
    return rewrite(plan, dst, problem=np.array(json.dumps(problem)))


# -- the bounded reader --------------------------------------------------------------------------


@pytest.mark.parametrize("kind, what", [
    ("zero", "a character device, not a regular file"),
    ("urandom link", "a character device, not a regular file"),
    ("fifo", "a FIFO (named pipe), not a regular file"),
    ("directory", "a directory, not a regular file"),
    ("oversize", "above the limit of 8 MB for MJCF files"),
])
def test_a_model_that_is_no_regular_file_or_too_large_is_refused_at_once(tmp_path, kind, what):
    """`plan --model` of /dev/zero, a .xml link to /dev/urandom, a FIFO, a directory, a 9 MB
    file: one line naming the file, exit 2, within seconds, nothing written (today /dev/zero is
    read without end and a FIFO waits forever)."""
    path = {"zero": Path("/dev/zero"), "urandom link": tmp_path / "robot.xml",
            "fifo": tmp_path / "fifo.xml", "directory": tmp_path / "folder.xml",
            "oversize": tmp_path / "big.xml"}[kind]
    if kind == "urandom link":
        path.symlink_to("/dev/urandom")
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "directory":
        path.mkdir()
    elif kind == "oversize":
        with open(path, "wb") as fh:
            fh.truncate(9_000_000)  # sparse: nothing written, 9 MB to read
    start = time.monotonic()
    done = cli("plan", "--model", str(path), "--out", str(tmp_path / "out"), cwd=tmp_path,
               timeout=120)
    assert done.returncode == 2, done.stderr[-2000:]
    err = one_error_line(done.stderr)
    assert str(path) in err and what in err, err
    assert not (tmp_path / "out").exists()
    assert time.monotonic() - start < 60


def test_the_reader_reads_at_most_one_byte_past_its_limit_whatever_st_size_says():
    """/proc/self/maps is a regular file whose st_size is 0 and whose text is longer than 16
    bytes: refused at the limit, not trusted to be empty; within the limit, read whole."""
    from gljmpa.planner.input_file import read_input

    assert os.stat("/proc/self/maps").st_size == 0
    with pytest.raises(ValueError, match="more than the limit of 16 bytes for MJCF files"):
        read_input("/proc/self/maps", "MJCF", limit=16)
    assert len(read_input("/proc/self/cmdline", "MJCF", limit=2**20)) > 0


def test_a_study_that_is_a_device_is_refused(tmp_path):
    done = cli("study", "/dev/zero", "--out", str(tmp_path / "out"), cwd=tmp_path, timeout=120)
    assert done.returncode == 2, done.stderr[-2000:]
    err = one_error_line(done.stderr)
    assert "/dev/zero" in err and "a character device, not a regular file" in err, err


def test_a_too_large_study_names_its_size_and_the_limit_not_a_line(tmp_path):
    """A 50 MB study file (sparse) is refused by its size, without being read; today it is read
    whole, then reported as a TOML error at line 1."""
    path = tmp_path / "huge.toml"
    with open(path, "wb") as fh:
        fh.truncate(50_000_000)
    with pytest.raises(StudyFileError) as exc:
        load_study(path)
    message = str(exc.value)
    assert message == f"{path}: 50 MB, above the limit of 4 MB for study files", message
    assert exc.value.line is None


# -- an MJCF's includes and assets ---------------------------------------------------------------


def test_an_mjcf_with_an_include_and_a_mesh_plans_from_another_folder(mjcf_plan, tmp_path,
                                                                      monkeypatch):
    """Planned from another folder, the include and the mesh are read from the model's folder;
    the plan carries them (the model folder is gone) and its replay reads none of the current
    folder's files: the compiled mesh has the tetrahedron's 4 vertices, not the decoy's 5."""
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "tet.obj").write_text(DECOY)
    (tmp_path / "parts.xml").write_text("<mujoco><option timestep='0.005'/></mujoco>")
    monkeypatch.chdir(tmp_path)
    problem, _, _ = load_plan_file(mjcf_plan)
    robot = problem.system.model
    assert "<include" not in robot.xml and "meshdir" not in robot.xml
    assert robot.assets == {"meshes/tet.obj": TETRAHEDRON.encode()}
    model = robot.mujoco_model(target=problem.y_d)
    assert model.nmesh == 1 and list(model.mesh_vertnum) == [4]


@pytest.mark.parametrize("include, mesh, message", [
    ("SENTINEL", "tet.obj", "is an absolute path"),
    ("../secret.xml", "tet.obj", "lies outside the model's folder"),
    ("parts.xml", "SENTINEL", "is an absolute path"),
    ("parts.xml", "../../secret.obj", "lies outside the model's folder"),
    ("parts.xml", "link.obj", "is a symbolic link out of the model's folder"),
])
def test_files_out_of_the_model_folder_are_refused_unopened(tmp_path, monkeypatch, include,
                                                             mesh, message):
    """An include or a mesh at an absolute path, a ``..`` out of the folder, a link out of it:
    refused naming it, and the file outside (a sentinel) never opened, from any current
    folder (today MuJoCo opens each, relative to the current folder)."""
    outside = Sentinel(tmp_path / "secret.xml")
    sentinel = str(outside.path)
    mesh_sentinel = Sentinel(tmp_path / "secret.obj")
    folder = tmp_path / "model"
    include = include.replace("SENTINEL", sentinel)
    xml = robot_folder(folder, include=include, mesh=mesh.replace("SENTINEL",
                                                                   str(mesh_sentinel.path)))
    (folder / "meshes" / "link.obj").symlink_to(mesh_sentinel.path)
    cwd = tmp_path / "a" / "b"
    cwd.mkdir(parents=True)
    monkeypatch.chdir(cwd)  # ../secret.xml of the current folder's parent: no such file
    with pytest.raises(ValueError, match=message) as exc:
        MJCFRobot.from_file(xml, ee_site="end_effector")
    assert str(xml) in str(exc.value)
    assert not outside.was_opened() and not mesh_sentinel.was_opened()


@pytest.mark.parametrize("change, message", [
    (lambda xml, s: xml.replace("<worldbody>", f'<include file="{s}"/><worldbody>', 1),
     "the MJCF includes"),
    (lambda xml, s: xml.replace("<worldbody>", '<include file="../secret.xml"/><worldbody>', 1),
     "the MJCF includes '../secret.xml'"),
    (lambda xml, s: xml.replace("meshes/tet.obj", s), "which it does not carry"),
    (lambda xml, s: xml.replace("<worldbody>", '<compiler meshdir=".."/><worldbody>', 1),
     "<compiler meshdir=…>"),
])
def test_a_plan_file_naming_a_file_outside_it_is_refused_unopened(mjcf_plan, tmp_path,
                                                                  monkeypatch, capsys, change,
                                                                  message):
    """A plan file whose stored MJCF includes /…/secret.xml or ../secret.xml, or names a mesh
    it does not carry: `simulate --plan` refuses it in one line and opens nothing (today the
    include is opened, relative to the current folder)."""
    outside = Sentinel(tmp_path / "secret.xml")
    cwd = tmp_path / "here"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    bad = with_robot_xml(mjcf_plan, tmp_path / "plan_GLJI_AB.npz",
                         lambda xml: change(xml, str(outside.path)))
    code = main(["simulate", "--plan", str(bad), "--out", str(tmp_path / "out"), "--quiet"])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2 and message in err and str(bad) in err, err
    assert not outside.was_opened()
    assert not (tmp_path / "out").exists()


def test_a_plan_file_carrying_an_asset_named_by_an_outside_path_is_refused(mjcf_plan, tmp_path,
                                                                           capsys):
    """The mesh's stored name turned into the sentinel's absolute path, in the MJCF and in the
    assets: refused by the name, the sentinel never opened."""
    outside = Sentinel(tmp_path / "secret.obj")
    with np.load(mjcf_plan, allow_pickle=False) as archive:
        problem = json.loads(str(archive["problem"]))
    model = problem["model"]
    model["xml"] = model["xml"].replace("meshes/tet.obj", str(outside.path))
    model["assets"] = {str(outside.path): model["assets"].pop("meshes/tet.obj")}
    bad = rewrite(mjcf_plan, tmp_path / "plan_GLJI_AB.npz", problem=np.array(json.dumps(problem)))
    code = main(["simulate", "--plan", str(bad), "--out", str(tmp_path / "out"), "--quiet"])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2 and "an MJCF asset must be named by a plain relative path" in err, err
    assert not outside.was_opened()


# -- plan archives -------------------------------------------------------------------------------


def _with_member_header(plan: Path, dst: Path, name: str, header: dict, body: bytes) -> Path:
    """A copy of ``plan`` whose member ``name`` is an .npy with ``header`` and ``body``."""
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, header)
    with zipfile.ZipFile(plan) as src, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as out:
        for info in src.infolist():
            data = src.read(info)
            out.writestr(info.filename, buffer.getvalue() + body
                         if info.filename == f"{name}.npy" else data)
    return dst


@pytest.mark.parametrize("header, message", [
    ({"descr": "<f8", "fortran_order": False, "shape": (10**11, 3)},
     "member x declares shape (100000000000, 3)"),
    ({"descr": "|O", "fortran_order": False, "shape": (3,)}, "member x holds object"),
])
def test_an_npy_header_is_checked_before_anything_is_allocated(mjcf_plan, tmp_path, capsys,
                                                               header, message):
    """A plan whose x.npy declares (1e11, 3) floats (2.4 TB) in 24 bytes, or objects: one line
    naming the file and the member, before any allocation (today: _ArrayMemoryError)."""
    bad = _with_member_header(mjcf_plan, tmp_path / "plan_GLJI_AB.npz", "x", header,
                              bytes(24))
    code = main(["simulate", "--plan", str(bad), "--out", str(tmp_path / "out"), "--quiet"])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2 and message in err and str(bad) in err, err


def test_a_deeply_nested_problem_header_names_the_file(mjcf_plan, tmp_path, capsys):
    deep = "[" * 100_000 + "]" * 100_000
    bad = rewrite(mjcf_plan, tmp_path / "plan_GLJI_AB.npz", problem=np.array(deep))
    code = main(["simulate", "--plan", str(bad), "--out", str(tmp_path / "out"), "--quiet"])
    err = one_error_line(capsys.readouterr().err)
    assert code == 2 and str(bad) in err and "nested too deeply" in err, err


# -- the replay defaults a plan carries ----------------------------------------------------------


def test_a_plan_of_the_ssrms_arm_replays_at_its_examples_time_step(tmp_path, capsys):
    """`plan --model ssrms` then `simulate --plan`: the replay uses the time step of the arm's
    example file (0.25 ms), not the 1 ms default; --timestep still wins."""
    example = tomllib.loads(model_path("ssrms").with_name("ssrms_robot.example.toml")
                            .read_text())
    assert example["timestep"] != 0.001
    code = main(["plan", "--model", "ssrms", "--inverse", "JP", "--harmonics", "1",
                 "--horizon", "1", "--max-iter", "1", "--quiet", "--no-figures", "--out",
                 str(tmp_path / "plan")])
    assert code in (0, 1)
    plan = tmp_path / "plan" / "plan_JP.npz"
    for extra, step in (([], example["timestep"]), (["--timestep", "0.0005"], 0.0005)):
        capsys.readouterr()
        main(["simulate", "--plan", str(plan), "--no-require-converged", "--out",
              str(tmp_path / f"sim{len(extra)}"), "--quiet", "--json", *extra])
        data = json.loads(capsys.readouterr().out)
        assert data["replay"]["timestep"] == step


@pytest.mark.parametrize("kind", ["fifo", "link", "device"])
def test_a_journal_that_is_no_regular_file_is_refused_without_waiting(tmp_path, kind):
    """A study folder may be shared: a FIFO, a device or a link in a journal's place is refused
    (a FIFO at once, not waited on), whether the journal is resumed or only read."""
    from gljmpa.studies.table import Journal, JournalError, read_table

    path = tmp_path / "cases.journal.csv"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "link":
        (tmp_path / "elsewhere.csv").write_text("key,value\n")
        path.symlink_to(tmp_path / "elsewhere.csv")
    else:
        path.symlink_to("/dev/zero")
    journal = Journal(path, ["key", "value"])
    started = time.monotonic()
    with pytest.raises(JournalError):
        journal.open()
    if kind != "link":  # done() and read_table follow a link, as a reader of a table may
        with pytest.raises(JournalError, match="not a regular file"):
            journal.done()
        with pytest.raises(ValueError, match="not a regular file"):
            read_table(path)
    assert time.monotonic() - started < 5  # a FIFO opened for reading would wait for ever
