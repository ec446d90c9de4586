"""An MJCF's files: its includes expanded, its assets carried with it, nothing else opened.

Given a path, MuJoCo resolves ``<include file=…>`` and the files of meshes, textures and height
fields against the model's folder; given a string, against the current directory, and it opens
absolute paths as they are. So gljmpa never lets MuJoCo open a file:

- :func:`read_mjcf` reads an MJCF file and what it refers to through the bounded reader
  (:mod:`gljmpa.planner.input_file`), from the model's own folder only: an absolute path, a
  ``..`` out of the folder or a symbolic link out of it is refused. It returns the model
  self-contained: each include replaced by the children of the included file's ``<mujoco>``
  (MuJoCo's rule; a nested include is looked for in the model's folder, then in the including
  file's), each asset file's bytes under its path in the folder (``meshes/arm.stl``), every
  ``file`` attribute set to that path and ``meshdir`` / ``texturedir`` / ``assetdir`` /
  ``strippath`` removed. A model that refers to no file is returned as written.
- :func:`spec_from_string` and :func:`model_from_string` compile such a model with its assets
  only, once :func:`check_self_contained` has refused any include and any file the model does
  not carry: MuJoCo looks in the assets first, so it opens nothing. A plan file stores the
  text and the assets; replaying it reads no file outside it.
"""

from __future__ import annotations

import os
import posixpath
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path

from gljmpa.planner.input_file import LIMITS, read_input, read_text, size_text

#: MJCF text a model may have at most, includes expanded (a saved plan stores it).
MAX_XML_CHARS = 2_000_000

#: Elements whose ``file`` MuJoCo looks for in ``meshdir``, and the texture's file attributes
#: (looked for in ``texturedir``).
_MESH_DIR = frozenset({"mesh", "hfield", "skin"})
_TEXTURE_FILES = frozenset({"file", "fileright", "fileleft", "fileup", "filedown", "filefront",
                            "fileback"})
#: ``<compiler>`` attributes that change where MuJoCo looks for a file.
_PATH_OPTIONS = ("meshdir", "texturedir", "assetdir", "strippath")


def _parse(text: str, where: str) -> ET.Element:
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise ValueError(f"{where} has a DOCTYPE or entities, which gljmpa does not read")
    try:
        return ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"{where} is not well-formed XML ({exc})") from None


def _references(root: ET.Element, where: str):
    """(element, attribute, value, "include" | "mesh" | "texture") of every file the MJCF
    names; ValueError for a file attribute gljmpa does not know how to look for."""
    for element in root.iter():
        for attribute, value in element.attrib.items():
            if not attribute.startswith("file"):
                continue
            tag = element.tag
            if tag == "include" and attribute == "file":
                yield element, attribute, value, "include"
            elif tag in _MESH_DIR and attribute == "file":
                yield element, attribute, value, "mesh"
            elif tag == "texture" and attribute in _TEXTURE_FILES:
                yield element, attribute, value, "texture"
            else:
                raise ValueError(f"{where}: <{tag} {attribute}={value!r}> names a file gljmpa "
                                 "does not read (it reads <include>, and the files of meshes, "
                                 "textures, height fields and skins)")


def _inside(folder: Path, name: str, bases: list[Path], what: str, where: str) -> Path:
    """The file ``name`` of ``bases`` (the first that has it), known to lie in ``folder``
    before anything outside it is looked at; ValueError if it lies outside or is missing."""
    if not name or os.path.isabs(name) or name.startswith("~"):
        raise ValueError(f"{where}: {what} {name!r} is an absolute path; an MJCF's files must "
                         f"lie in its folder {str(folder)!r}, named relative to it")
    real = os.path.realpath(folder)
    for base in bases:
        lexical = os.path.normpath(os.path.join(base, name))
        if os.path.commonpath([lexical, str(folder)]) != str(folder):
            raise ValueError(f"{where}: {what} {name!r} lies outside the model's folder "
                             f"{str(folder)!r}")
        resolved = os.path.realpath(lexical)
        if os.path.commonpath([resolved, real]) != real:
            raise ValueError(f"{where}: {what} {name!r} is a symbolic link out of the model's "
                             f"folder {str(folder)!r}")
        if os.path.lexists(lexical) or base is bases[-1]:
            return Path(lexical)
    raise AssertionError  # pragma: no cover


def _expand(element: ET.Element, folder: Path, including: Path, seen: set, size: list) -> None:
    """Replace every ``<include>`` below ``element`` by the included file's children."""
    children = []
    for child in element:
        if child.tag != "include":
            _expand(child, folder, including, seen, size)
            children.append(child)
            continue
        where = f"MJCF file {str(including)!r}"
        name = child.get("file")
        if name is None:
            raise ValueError(f"{where}: an <include> without a file")
        path = _inside(folder, name, [folder, including.parent], "the included file", where)
        if path in seen:
            raise ValueError(f"{where}: {name!r} is included twice")
        seen.add(path)
        text = read_text(path, "MJCF")
        size[0] += len(text)
        if size[0] > MAX_XML_CHARS:
            raise ValueError(f"{where}: with its includes, more than {MAX_XML_CHARS} "
                             "characters of MJCF")
        root = _parse(text, f"MJCF file {str(path)!r}")
        if root.tag != "mujoco":
            raise ValueError(f"MJCF file {str(path)!r}: an included file's root must be "
                             f"<mujoco>, not <{root.tag}>")
        _expand(root, folder, path, seen, size)
        children.extend(root)
    element[:] = children


def _directories(root: ET.Element) -> tuple[str, str, bool]:
    """(meshdir, texturedir, strippath) as MuJoCo reads ``<compiler>``: ``assetdir`` sets both
    directories, ``meshdir`` and ``texturedir`` take precedence over it; the last one wins."""
    mesh = texture = asset = ""
    given_mesh = given_texture = False
    strip = False
    for compiler in root.iter("compiler"):
        asset = compiler.get("assetdir", asset)
        if "meshdir" in compiler.attrib:
            mesh, given_mesh = compiler.get("meshdir"), True
        if "texturedir" in compiler.attrib:
            texture, given_texture = compiler.get("texturedir"), True
        strip = compiler.get("strippath", "true" if strip else "false") == "true"
    return (mesh if given_mesh else asset), (texture if given_texture else asset), strip


def read_mjcf(path: str | os.PathLike) -> tuple[str, dict[str, bytes]]:
    """(MJCF text, assets) of the MJCF file ``path``, self-contained (module docstring).

    Raises
    ------
    FileNotFoundError
        No file at ``path`` (a :class:`~gljmpa.planner.input_file.MissingInputFile`).
    ValueError
        ``path`` or a file it refers to is not a regular file, too large, not UTF-8, not
        well-formed, outside the model's folder or missing; the message names the file.
    """
    path = Path(path)
    text = read_text(path, "MJCF")
    where = f"MJCF file {str(path)!r}"
    if len(text) > MAX_XML_CHARS:
        raise ValueError(f"{where} has {len(text):,} characters, above the limit of "
                         f"{MAX_XML_CHARS:,} for an MJCF")
    root = _parse(text, where)
    if not list(_references(root, where)):
        return text, {}
    folder = Path(os.path.abspath(path)).parent
    _expand(root, folder, Path(os.path.abspath(path)), set(), [len(text)])
    mesh_dir, texture_dir, strip = _directories(root)
    assets: dict[str, bytes] = {}
    for element, attribute, value, kind in _references(root, where):
        directory = mesh_dir if kind == "mesh" else texture_dir
        if os.path.isabs(directory):
            raise ValueError(f"{where}: <compiler {kind}dir={directory!r}> is an absolute "
                             f"path; an MJCF's files must lie in its folder {str(folder)!r}")
        name = posixpath.basename(value) if strip else value
        file = _inside(folder, os.path.join(directory, name), [folder],
                       f"<{element.tag} {attribute}>", where)
        key = file.relative_to(folder).as_posix()
        if key not in assets:
            assets[key] = read_input(file, "MJCF asset")
            total = sum(len(b) for b in assets.values())
            if total > LIMITS["MJCF asset"]:
                raise ValueError(f"{where}: its asset files have more than "
                                 f"{size_text(LIMITS['MJCF asset'])} together, the limit")
        element.set(attribute, key)
    for compiler in root.iter("compiler"):
        for option in _PATH_OPTIONS:
            compiler.attrib.pop(option, None)
    text = ET.tostring(root, encoding="unicode")
    if len(text) > MAX_XML_CHARS:
        raise ValueError(f"{where}: with its includes, more than {MAX_XML_CHARS} characters "
                         "of MJCF")
    return text, assets


def check_asset_name(name) -> None:
    """ValueError unless ``name`` is a plain relative path (``meshes/arm.stl``): what
    :func:`read_mjcf` names an asset."""
    if not (isinstance(name, str) and name and name == name.strip()
            and not name.startswith(("/", "~", "..")) and "\\" not in name
            and all(c >= " " for c in name) and posixpath.normpath(name) == name):
        raise ValueError(f"an MJCF asset must be named by a plain relative path, got {name!r}")


def check_self_contained(xml: str, assets: Mapping[str, bytes]) -> None:
    """ValueError if compiling ``xml`` with ``assets`` could open a file: an include, a
    file the assets do not carry, or a ``<compiler>`` option that moves where files are."""
    where = "the MJCF"
    root = _parse(xml, where)
    references = list(_references(root, where))
    for _, _, value, kind in references:
        if kind == "include":
            raise ValueError(f"{where} includes {value!r}: a stored model has its includes "
                             "expanded (gljmpa reads includes only from a model's own folder, "
                             "loading its file)")
        if value not in assets:
            raise ValueError(f"{where} names the file {value!r}, which it does not carry: a "
                             "stored model holds its asset files (gljmpa reads them only from "
                             "a model's own folder, loading its file)")
    if references:
        for compiler in root.iter("compiler"):
            moved = [option for option in _PATH_OPTIONS if option in compiler.attrib]
            if moved:
                raise ValueError(f"{where} has <compiler {moved[0]}=…> beside the files it "
                                 "carries, which would make MuJoCo look for them elsewhere")


def _mujoco_error(exc: Exception) -> ValueError:
    return ValueError(f"MuJoCo rejected the MJCF: {' '.join(str(exc).split())}")


def spec_from_string(xml: str, assets: Mapping[str, bytes]):
    """``mujoco.MjSpec`` of ``xml`` with ``assets`` and nothing from disk (ValueError if not
    self-contained or MuJoCo rejects it)."""
    import mujoco

    check_self_contained(xml, assets)
    try:
        return mujoco.MjSpec.from_string(xml, assets=dict(assets))
    except ValueError as exc:
        raise _mujoco_error(exc) from None


def model_from_string(xml: str, assets: Mapping[str, bytes]):
    """``mujoco.MjModel`` of ``xml`` with ``assets`` and nothing from disk (ValueError if not
    self-contained or MuJoCo rejects it)."""
    import mujoco

    check_self_contained(xml, assets)
    try:
        return mujoco.MjModel.from_xml_string(xml, dict(assets))
    except ValueError as exc:
        raise _mujoco_error(exc) from None
