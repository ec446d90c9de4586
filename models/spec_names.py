"""How gljmpa refers to a robot's own MJCF elements, and names the ones it adds.

**References to the user's elements.** A joint or body of the robot is referred to by its name,
or, when the MJCF leaves it unnamed, by its id in the compiled model (an int:
``model.joint(i)`` and ``model.body(i)`` take an id as they take a name) — never by a made-up
name, which no model would contain (:func:`reference`). The ids are the same in every model
gljmpa compiles from the robot's MJCF: gljmpa adds no joint, and the base (the world's only
child, :func:`gljmpa.models.mjcf_tree.tree_from_model`) stays body 1 whatever is added below
it. In an ``MjSpec``, :func:`element` finds the element a reference means, and where MuJoCo
wants a name (an actuator's or a tendon's joint, a sensor's frame) :func:`name_of` gives an
unnamed one a name of gljmpa's.

**Names gljmpa adds.** Motors, the fast replay's ramps, feedback tendons and sensors, the target
marker, the plant's payload: each name is checked against every name of its kind already in the
spec (:func:`unique_name`; MuJoCo's names are unique per kind of element: two actuators may not
share one, an actuator and a tendon may). A user's body already called ``gljmpa_payload`` keeps
its name and the payload becomes ``gljmpa_payload_2``. Callers keep the names they were given.
"""

from __future__ import annotations

#: The element kinds gljmpa names or looks up, and the ``MjSpec`` attribute listing them.
KINDS = {"body": "bodies", "joint": "joints", "geom": "geoms", "site": "sites",
         "camera": "cameras", "light": "lights", "actuator": "actuators", "tendon": "tendons",
         "sensor": "sensors"}


def reference(name: str | None, index: int) -> str | int:
    """The reference of element ``index`` of a compiled model whose name is ``name``
    (``mj_id2name``'s answer: None or "" for an unnamed element)."""
    return name if name else int(index)


def label(ref: str | int) -> str:
    """Text for a reference in messages and labels: the name, or ``#`` and the id."""
    return ref if isinstance(ref, str) else f"#{ref}"


def taken(spec, kind: str) -> set[str]:
    """Every name of the elements of ``kind`` in ``spec``."""
    return {e.name for e in getattr(spec, KINDS[kind]) if e.name}


def unique_name(spec, kind: str, stem: str) -> str:
    """``stem``, or ``stem_2``, ``stem_3``… : the first that no element of ``kind`` in ``spec``
    is called."""
    names = taken(spec, kind)
    name, k = stem, 1
    while name in names:
        k += 1
        name = f"{stem}_{k}"
    return name


def element(spec, kind: str, ref: str | int):
    """The element of ``kind`` in ``spec`` that ``ref`` (a name, or an id in the compiled
    model) refers to.

    Raises
    ------
    RuntimeError
        No such element: gljmpa's reference is wrong (a bug, not a fault of the model).
    """
    if isinstance(ref, str):
        found = getattr(spec, kind)(ref)
    else:
        elements = getattr(spec, KINDS[kind])
        if any(e.id < 0 for e in elements):  # ids are given by the compiler
            compile_additions(spec, "the robot's MuJoCo model")
        found = next((e for e in elements if e.id == ref), None)
    if found is None:
        raise RuntimeError(f"gljmpa lost the robot's {kind} {label(ref)} in its MuJoCo model "
                           "(a bug in gljmpa; please report it)")
    return found


def name_of(spec, kind: str, ref: str | int) -> str:
    """The name of the element ``ref`` refers to; an unnamed one is named
    ``gljmpa_<kind>_<id>`` (made unique) first, so that other elements can point at it."""
    found = element(spec, kind, ref)
    if not found.name:
        found.name = unique_name(spec, kind, f"gljmpa_{kind}_{found.id}")
    return found.name


def compile_additions(spec, what: str):
    """``spec.compile()`` of a robot's MJCF that MuJoCo accepted, edited by gljmpa: a failure is
    gljmpa's own, and said so (RuntimeError naming ``what`` was being built)."""
    try:
        return spec.compile()
    except ValueError as exc:
        raise RuntimeError(f"gljmpa could not build {what}: MuJoCo accepted the robot's MJCF but "
                           f"not gljmpa's additions to it (a bug in gljmpa; please report it): "
                           f"{' '.join(str(exc).split())}") from None
