<mujoco model="SSRMS-type 7-joint arm on a free-floating base">
  <!--
  Mass properties: Table 2, "Dynamic parameters of SSRMS-type 7 DOF space manipulator", of
    "Kinematic and Dynamic Characteristics of the Free-Floating Space Manipulator with
    Free-Swinging Joint Failure", International Journal of Aerospace Engineering (Hindawi),
    2019, article ID 2679152, https://doi.org/10.1155/2019/2679152
  Every link's mass, principal inertia about its centroid (kg m²) and centroid position in its
  own frame are that table's, row by row (row 0 is the base).

  Kinematics (not in that table; our reading, stated so that it can be checked and changed):
  - the joint sequence is the SSRMS's roll, yaw, pitch, pitch, pitch, yaw, roll;
  - each link's length is twice the table's centroid offset (0.5, 0.5, 5, 5, 0.5, 0.5, 1.1 m)
    and the next joint sits at its far end; the end effector is the far end of link 7, 1.1 m
    from joint 7;
  - the base is the cube whose inertia the table gives (I = m s²/6: s = 2.449 m), and the arm
    is mounted at the centre of its +y face.
  With every joint at 0 the booms lie along +x and the wrist points along +z.

  Where the table does not fit that reading (said here rather than hidden):
  - Links 1-6 are uniform rods: their transverse inertia is m L²/12 of the length above
    (42.5 kg, 0.5 m: 0.8854; 70 kg, 5 m: 145.8333), their axial one that of a 0.05 m radius.
    Link 7's 1.2750 kg m² is m L²/12 of a 0.6 m rod, not of a 1.1 m one (4.2854). We keep the
    table's mass properties exactly (they are the dynamics the source cites) and the 1.1 m
    length of the rule above (the end effector where the other links' rule puts it), so link 7
    is not a uniform rod: its mass lies closer to its centroid than a rod's would.
    The drawn capsule (1.1 m) is geometry only: inertiafromgeom is off.
  - The base row reads "106" kg and "Diag[106, 106, 106]" kg m². In the journal's typesetting
    this may be 10^6 with the superscript lost (an ISS-sized base); a 2.449 m cube of 106 kg is
    7 kg/m³. We use 106 as printed: a base lighter than the arm (352.5 kg), so the arm's motion
    turns and moves it a lot, the case a free-floating planner is for. With 10^6 the base
    would hardly move (about 1e-4 as much) and the arm would act nearly as a fixed-base one.
  -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 0">
    <flag gravity="disable"/>
  </option>
  <visual>
    <global offwidth="1920" offheight="1080" fovy="40"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1"/>
    <map znear="0.01" zfar="200"/>
  </visual>
  <default>
    <!-- Every geom collides (MuJoCo's filter leaves out parent and child links). gljmpa plans
         with them (clearance from the example's [limits]) and replays with contacts on. -->
    <geom contype="1" conaffinity="1"/>
    <!-- The SSRMS's joint range, ±270° (±4.712389 rad), on every arm joint. -->
    <joint type="hinge" armature="0" damping="0" frictionloss="0" limited="true"
           range="-4.71238898038469 4.71238898038469"/>
    <default class="joint_link">
      <geom type="capsule" size="0.14" rgba="0.35 0.55 0.85 1"/>
    </default>
    <default class="boom">
      <geom type="capsule" size="0.18" rgba="0.85 0.86 0.88 1"/>
    </default>
  </default>
  <worldbody>
    <light name="top" pos="0 0 40" dir="0 0 -1" directional="true"/>
    <body name="base" pos="0 0 0">
      <freejoint name="base_free"/>
      <inertial pos="0 0 0" mass="106" diaginertia="106 106 106"/>
      <geom name="base" type="box" size="1.2247 1.2247 1.2247" rgba="0.80 0.72 0.35 1"/>
      <geom name="panel_pos" type="box" pos="0 0 3.2247" size="0.9 0.02 2.0"
            rgba="0.15 0.2 0.45 1"/>
      <geom name="panel_neg" type="box" pos="0 0 -3.2247" size="0.9 0.02 2.0"
            rgba="0.15 0.2 0.45 1"/>
      <body name="link1" pos="0 1.2247 0">
        <joint name="j1_roll" axis="0 1 0"/>
        <inertial pos="0 0.25 0" mass="42.5" diaginertia="0.8854 0.0531 0.8854"/>
        <geom class="joint_link" fromto="0 0 0 0 0.5 0"/>
        <body name="link2" pos="0 0.5 0">
          <joint name="j2_yaw" axis="0 0 1"/>
          <inertial pos="0 0.25 0" mass="42.5" diaginertia="0.8854 0.0531 0.8854"/>
          <geom class="joint_link" fromto="0 0 0 0 0.5 0"/>
          <body name="link3" pos="0 0.5 0">
            <joint name="j3_pitch" axis="0 1 0"/>
            <inertial pos="2.5 0 0" mass="70" diaginertia="0.0875 145.8333 145.8333"/>
            <geom class="boom" fromto="0 0 0 5 0 0"/>
            <body name="link4" pos="5 0 0">
              <joint name="j4_pitch" axis="0 1 0"/>
              <inertial pos="2.5 0 0" mass="70" diaginertia="0.0875 145.8333 145.8333"/>
              <geom class="boom" fromto="0 0 0 5 0 0"/>
              <body name="link5" pos="5 0 0">
                <joint name="j5_pitch" axis="0 1 0"/>
                <inertial pos="0 0 0.25" mass="42.5" diaginertia="0.8854 0.8854 0.0531"/>
                <geom class="joint_link" fromto="0 0 0 0 0 0.5"/>
                <body name="link6" pos="0 0 0.5">
                  <joint name="j6_yaw" axis="1 0 0"/>
                  <inertial pos="0 0 0.25" mass="42.5" diaginertia="0.8854 0.8854 0.0531"/>
                  <geom class="joint_link" fromto="0 0 0 0 0 0.5"/>
                  <body name="link7" pos="0 0 0.5">
                    <joint name="j7_roll" axis="0 0 1"/>
                    <inertial pos="0 0 0.55" mass="42.5" diaginertia="1.2750 1.2750 0.0531"/>
                    <geom class="joint_link" fromto="0 0 0 0 0 1.1" rgba="0.45 0.75 0.55 1"/>
                    <site name="ee" type="sphere" pos="0 0 1.1" size="0.2" rgba="1 1 1 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
