"""The SSRMS-type arm's file against its cited source and the reading its comment states.

The source is Table 2 of "Kinematic and Dynamic Characteristics of the Free-Floating Space
Manipulator with Free-Swinging Joint Failure" (Int. J. Aerospace Eng. 2019, 2679152): the rows
below are typed from it, and the compiled model (MuJoCo's own body_mass, body_inertia,
body_ipos, site positions) is checked against them and against the closed forms the file's
comment uses (a uniform rod's transverse inertia m L² / 12).
"""

from __future__ import annotations

from importlib.resources import files

import mujoco
import numpy as np
import pytest

#: Table 2, rows 1-7: mass [kg], centroid offset along the link [m], transverse inertia [kg m²].
TABLE_2_LINKS = [
    (42.5, 0.25, 0.8854), (42.5, 0.25, 0.8854), (70.0, 2.5, 145.8333), (70.0, 2.5, 145.8333),
    (42.5, 0.25, 0.8854), (42.5, 0.25, 0.8854), (42.5, 0.55, 1.2750),
]
#: Table 2, row 0 (the base) as printed: "106" kg, "Diag[106, 106, 106]" kg m².
TABLE_2_BASE = (106.0, 106.0)


@pytest.fixture(scope="module")
def ssrms() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(files("gljmpa.models") / "ssrms_robot.xml"))


def _link(model: mujoco.MjModel, i: int) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"link{i}")


def test_mass_properties_are_table_2s_as_printed(ssrms):
    base = mujoco.mj_name2id(ssrms, mujoco.mjtObj.mjOBJ_BODY, "base")
    assert ssrms.body_mass[base] == TABLE_2_BASE[0]
    np.testing.assert_array_equal(ssrms.body_inertia[base], [TABLE_2_BASE[1]] * 3)
    for i, (mass, offset, transverse) in enumerate(TABLE_2_LINKS, start=1):
        b = _link(ssrms, i)
        assert ssrms.body_mass[b] == mass
        assert np.linalg.norm(ssrms.body_ipos[b]) == pytest.approx(offset, abs=1e-12)
        assert sorted(ssrms.body_inertia[b])[1:] == pytest.approx([transverse] * 2, abs=1e-12)
    assert sum(m for m, _, _ in TABLE_2_LINKS) == 352.5  # the arm, as the comment says


def test_links_1_to_6_are_uniform_rods_twice_their_centroid_offset_long(ssrms):
    for mass, offset, transverse in TABLE_2_LINKS[:6]:
        # the table rounds to 4 decimals: within half a unit of the last place
        assert mass * (2 * offset) ** 2 / 12 == pytest.approx(transverse, abs=5e-5)


def test_link_7s_inertia_is_a_0_6_m_rods_while_its_end_effector_is_at_1_1_m(ssrms):
    """The reading the file states: the table's inertia kept, the length rule kept, so link 7
    is not a uniform rod (a uniform 1.1 m rod would have 4.2854 kg m²)."""
    mass, offset, transverse = TABLE_2_LINKS[6]
    assert mass * 0.6**2 / 12 == pytest.approx(transverse, abs=5e-5)
    assert mass * (2 * offset) ** 2 / 12 == pytest.approx(4.2854, abs=5e-5)
    site = mujoco.mj_name2id(ssrms, mujoco.mjtObj.mjOBJ_SITE, "ee")
    assert ssrms.site_bodyid[site] == _link(ssrms, 7)
    assert np.linalg.norm(ssrms.site_pos[site]) == pytest.approx(2 * offset, abs=1e-12)


def test_the_base_is_the_cube_of_its_inertia(ssrms):
    """I = m s² / 6 of a cube gives s = 2.449 m for the printed row (and for 10⁶ in both)."""
    mass, inertia = TABLE_2_BASE
    side = np.sqrt(6 * inertia / mass)
    box = mujoco.mj_name2id(ssrms, mujoco.mjtObj.mjOBJ_GEOM, "base")
    assert ssrms.geom_type[box] == mujoco.mjtGeom.mjGEOM_BOX
    np.testing.assert_allclose(2 * ssrms.geom_size[box], [side] * 3, atol=1e-4)
    assert mass / side**3 == pytest.approx(7.21, abs=0.01)  # kg/m³: why 106 is in doubt
