<mujoco model="Carleton SPOT chaser with its 3-link arm (free-floating, planar)">
  <!--
  Source: the code accompanying K. Hovell and S. Ulrich, "Manipulator-based spacecraft capture
    and simultaneous stabilization using deep reinforcement learning guidance", Journal of
    Guidance, Control, and Dynamics, 2021: repository Kirkados/JGCD_2021, file
    environment_manipulator.py, class Environment, "Physical properties (See Fig. 3.1 in Alex
    Crain's MASc Thesis for definitions)"; its inertias are marked "from Crain and Ulrich"
    (A. Crain, MASc thesis, Carleton University). Read from that file, as printed:
  - base (the chaser): MASS = 11.211 kg, INERTIA = 0.202150 kg m², a square of LENGTH = 0.3 m;
    the shoulder at B0 = 0.2515 m from the base's centre of mass, at PHI = 74.3106 deg;
  - links 1-3: M = 0.3450, 0.3350, 0.1110 kg; A (joint to centre of mass) = 0.196822,
    0.198152, 0.062097 m; B (centre of mass to the next joint) = 0.107678, 0.106348,
    0.025153 m; INERTIA1-3 (about the centre of mass) = 0.003704, 0.003506, 0.000106 kg m²;
  - the end effector at the far end of link 3 (joint 3 + A3 + B3);
  - ANGLE_LIMIT = pi/2 on every joint ("a hard limit ... to protect the arm from hitting the
    chaser"); MAX_ARM_ANGULAR_VELOCITY = 30 deg/s (in spot_robot.example.toml's [limits]:
    MJCF has no rate limit); MAX_JOINT1n2_TORQUE = 0.02 N m and MAX_JOINT3_TORQUE = 0.0002 N m,
    both marked there "Limited by the simulator NOT EXPERIMENT" (the simulator's limits, not
    the hardware's).

  Our reading of the file's formulas (update_end_effector_and_docking_locations, the
  Jacobians Jc1, Jc2 and the mass matrix, which agree with it):
  - the base body's origin is its centre of mass and the centre of the square, whose sides
    are along the body axes (the drawn chaser_points_body);
  - the shoulder is at B0 (cos PHI, sin PHI) in the body frame, PHI measured from the body x
    axis towards y: (0.068011, 0.242130) m, which is 0.092 m beyond the square's +y face (the
    file says nothing of what is between; no geometry is put there);
  - link i points along pi/2 + phi + theta1 + ... + thetai: every body frame here is the
    base's turned by the joints, and each link lies along its body's +y axis, so with every
    joint at 0 the arm points straight out along the base's +y. (Jc3 writes PHI where the
    other formulas write pi/2; we follow the end effector's formula, the mass matrix and
    Jc1, Jc2.)
  - a planar model: only the inertias about z enter. The other two principal inertias are set
    equal to it (a valid inertia; they act on no motion in this plane). inertiafromgeom is
    off: the geoms are geometry only.

  Free-floating: the chaser's thrusters and reaction wheel (MAX_THRUST, MAX_BODY_TORQUE in
  the file) are off; the base moves only by the arm's reaction (zero gravity, no table
  friction). Actuators: a motor per arm joint, gear 1, the file's torque limits as forcerange
  and ctrlrange.

  Collision geometry (our choice; the file checks only the chaser and target squares and the
  end effector): the base is the 0.3 m square, a box 0.3 m high; the links are capsules of
  radius 0.02 m along their length A + B (0.3045, 0.3045, 0.08725 m); everything is centred
  in the plane z = 0, so the distances MuJoCo measures are the planar ones. Contacts are on
  (contype 1, conaffinity 1); MuJoCo's default filter leaves out parent-child pairs (base and
  link 1, link 1 and 2, link 2 and 3). The table geom is drawn only (contype 0). Inside the
  +-pi/2 limits link 3 can still reach into the base (2.1 cm deep at theta = (pi/2, pi/2,
  pi/2)): the example's [limits] clearance keeps it off.
  -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 0">
    <flag gravity="disable"/>
  </option>
  <visual>
    <global offwidth="1920" offheight="1080"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.55 0.55 0.55" specular="0.1 0.1 0.1"/>
    <quality shadowsize="2048"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.20 0.23 0.28"
             rgb2="0.25 0.28 0.33" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0"/>
  </asset>
  <default>
    <geom contype="1" conaffinity="1"/>
    <joint armature="0" damping="0" frictionloss="0"/>
    <default class="link">
      <geom type="capsule" size="0.02" rgba="0.35 0.55 0.85 1"/>
      <joint type="hinge" axis="0 0 1" limited="true"
             range="-1.5707963267948966 1.5707963267948966"/>
    </default>
  </default>
  <worldbody>
    <light name="top" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="table" type="plane" size="3 3 0.1" pos="0 0 -0.16" material="grid"
          contype="0" conaffinity="0"/>
    <body name="base" pos="0 0 0">
      <joint name="base_x" type="slide" axis="1 0 0" limited="false"/>
      <joint name="base_y" type="slide" axis="0 1 0" limited="false"/>
      <joint name="phi" type="hinge" axis="0 0 1" limited="false"/>
      <inertial pos="0 0 0" mass="11.211" diaginertia="0.20215 0.20215 0.20215"/>
      <geom name="base" type="box" size="0.15 0.15 0.15" rgba="0.80 0.72 0.35 1"/>
      <site name="base_axis" type="box" pos="0.1 0 0.155" size="0.05 0.006 0.004"
            rgba="0.2 0.2 0.2 1"/>
      <site name="target" type="sphere" pos="0.3 0.6 0" size="0.02" rgba="1 0.1 0.1 1"/>
      <body name="link1" pos="0.0680112181717378 0.24212956077851439 0">
        <joint name="theta1" class="link"/>
        <inertial pos="0 0.196822 0" mass="0.345" diaginertia="0.003704 0.003704 0.003704"/>
        <geom name="link1" class="link" fromto="0 0 0 0 0.3045 0"/>
        <body name="link2" pos="0 0.3045 0">
          <joint name="theta2" class="link"/>
          <inertial pos="0 0.198152 0" mass="0.335" diaginertia="0.003506 0.003506 0.003506"/>
          <geom name="link2" class="link" fromto="0 0 0 0 0.3045 0" rgba="0.45 0.75 0.55 1"/>
          <body name="link3" pos="0 0.3045 0">
            <joint name="theta3" class="link"/>
            <inertial pos="0 0.062097 0" mass="0.111"
                      diaginertia="0.000106 0.000106 0.000106"/>
            <geom name="link3" class="link" fromto="0 0 0 0 0.08725 0"
                  rgba="0.85 0.45 0.35 1"/>
            <site name="end_effector" type="sphere" pos="0 0.08725 0" size="0.015"
                  rgba="1 1 1 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau1" joint="theta1" gear="1" ctrlrange="-0.02 0.02" forcerange="-0.02 0.02"
           ctrllimited="true" forcelimited="true"/>
    <motor name="tau2" joint="theta2" gear="1" ctrlrange="-0.02 0.02" forcerange="-0.02 0.02"
           ctrllimited="true" forcelimited="true"/>
    <motor name="tau3" joint="theta3" gear="1" ctrlrange="-0.0002 0.0002"
           forcerange="-0.0002 0.0002" ctrllimited="true" forcelimited="true"/>
  </actuator>
</mujoco>
