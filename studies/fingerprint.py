"""Which study a folder holds: ``study.json``, checked before a study resumes into it.

The first run into a folder writes the study file's settings there (every table, as parsed;
not the file's path). A later run compares its own settings with them: the same study resumes
from its journals; a different one is refused with the settings that differ, unless the user
adds it to the folder (``add=True``, ``gljmpa study --add``), which records it beside the first.
Rows are keyed by everything that determines them, so studies added to one folder share what
they have in common and nothing else.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from gljmpa.planner.atomic import write_json
from gljmpa.planner.input_file import read_input

from .spec import StudySpec

FINGERPRINT = "study.json"


class StudyFolderError(ValueError):
    """A folder made by another study; the message names the settings that differ."""


def settings(spec: StudySpec) -> dict:
    """The study's settings as JSON data: every table of the file, as parsed."""
    data = dataclasses.asdict(spec)
    data.pop("source", None)
    problem = data["problem"]
    if problem["robot"] is None or problem["constraints"] == "none":
        # the SRC declares no limits, and "none" imposes none: the study is the one that an
        # earlier gljmpa, without the key, recorded (its folder resumes)
        del problem["constraints"], problem["limits"]
    return json.loads(json.dumps(data))


def _flat(data, prefix: str = "") -> dict[str, object]:
    out = {}
    for key, value in data.items():
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict):
            out.update(_flat(value, name))
        else:
            out[name] = value
    return out


def differences(here: dict, there: dict) -> list[str]:
    """``[table] key: A here, B in the folder`` for every setting that differs."""
    a, b = _flat(here), _flat(there)
    out = []
    for name in sorted(set(a) | set(b)):
        if a.get(name) != b.get(name):
            table, _, key = name.partition(".")
            out.append(f"[{table}] {key}: {json.dumps(a.get(name))} here, "
                       f"{json.dumps(b.get(name))} in the folder")
    return out


def check_folder(spec: StudySpec, out: Path, *, add: bool = False) -> None:
    """Record ``spec`` in ``out``, or check it against the study recorded there.

    Raises
    ------
    StudyFolderError
        ``out`` holds another study and ``add`` is False, or its ``study.json`` is unreadable.
    """
    path = Path(out) / FINGERPRINT
    mine = settings(spec)
    if not path.exists():
        if any(Path(out).glob("*.journal.csv")):
            raise StudyFolderError(f"{str(out)!r} holds study journals but no {FINGERPRINT}: "
                                   "it was made by an older gljmpa or another tool; use a new "
                                   "--out")
        write_json(path, {"studies": [mine]})
        return
    try:
        recorded = json.loads(read_input(path, "study fingerprint"))["studies"]
        assert isinstance(recorded, list) and all(isinstance(s, dict) for s in recorded)
    except (OSError, ValueError, KeyError, TypeError, AssertionError, RecursionError):
        raise StudyFolderError(f"{str(path)!r} is not a study fingerprint written by gljmpa; "
                               "use another --out") from None
    if mine in recorded:
        return
    if not add:
        diff = differences(mine, recorded[0])
        raise StudyFolderError(
            f"{str(out)!r} holds the results of another study "
            f"({recorded[0]['study']['name']!r}): {'; '.join(diff[:4])}"
            f"{' …' if len(diff) > 4 else ''}. Resume it with its own file, use another --out, "
            "or add this study to the folder with --add")
    write_json(path, {"studies": [*recorded, mine]})
