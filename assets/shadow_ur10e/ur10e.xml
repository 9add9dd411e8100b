<!--
  Universal Robots UR10e, written for naf-bench from the manufacturer's published data
  ("DH parameters for calculations of kinematics and dynamics", Universal Robots):

    joint  theta   d (m)     a (m)      alpha (rad)   link mass (kg)  centre of mass in DH frame i (m)
    1      q1      0.1807    0          pi/2          7.369           (0.021, 0.000, 0.027)
    2      q2      0         -0.6127    0             13.051          (0.380, 0.000, 0.158)
    3      q3      0         -0.57155   0             3.989           (0.240, 0.000, 0.068)
    4      q4      0.17415   0          pi/2          2.100           (0.000, 0.007, 0.018)
    5      q5      0.11985   0          -pi/2         1.980           (0.000, 0.007, 0.018)
    6      q6      0.11655   0          0             0.615           (0.000, 0.000, -0.026)

  Each body IS the DH frame i (standard DH: T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)): body pos/orientation
  are Tz(d_i) Tx(a_i) Rx(alpha_i) in frame i-1, and each hinge sits at frame i-1's origin about frame i-1's z,
  written in body i's own coordinates (pos = -Rx(alpha_i)^T (a_i, 0, d_i), axis = Rx(alpha_i)^T z). With all joints
  at zero the arm is stretched along the base's -x. wrist_3_link is frame 6, the tool flange (site "flange",
  z out of the flange).

  Joint limits: +-2 pi on every joint as published, except the elbow, limited to +-pi (as in Universal Robots'
  ROS description) because beyond it the forearm passes through the upper arm.
  Inertia tensors are not published: each link's is that of a solid cylinder of the link's mass and rough size.
  Armature stands in for the reflected inertia of the harmonic drives; damping for their viscous friction.

  Collision geometry: capsules along the links and around the joint housings, radii from the published outer
  dimensions (base 190 mm, tubes 120 / 90 mm). They are rendered too, in geom group 5 (the sensor cameras show groups 0-2 only): the arm has no separate meshes.
  The real links are offset sideways along the joint axes (upper arm 0.176 m, forearm 0.039 m, wrist 1
  0.174 m from the base axis); the DH parameters only carry their sum, d4, but the capsules sit where the tubes are.
  contype 1 / conaffinity 0 like the hand's geoms: the arm touches the table, pedestal and objects, never itself
  or the hand.

  Actuators, gravity compensation and the hand are added by naf_bench/sim/robot.py (gains are configuration).
-->
<mujoco model="ur10e">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="ur10e">
      <joint type="hinge" damping="2" armature="0.2" range="-6.283185307179586 6.283185307179586"/>
      <geom type="capsule" contype="1" conaffinity="0" condim="3" group="5" friction="0.8 0.005 0.0001" rgba="0.62 0.66 0.72 1"/>
      <default class="ur10e_wrist">
        <joint damping="0.5" armature="0.05"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="base" childclass="ur10e">
      <inertial pos="0 0 0.04" mass="4.0" diaginertia="0.0061 0.0061 0.0045"/>
      <geom name="base" type="cylinder" size="0.095 0.045" pos="0 0 0.045" rgba="0.25 0.27 0.3 1"/>
      <body name="shoulder_link" pos="0 0 0.1807" axisangle="1 0 0 1.5707963267948966">
        <inertial pos="0.021 0 0.027" mass="7.369" diaginertia="0.0349 0.0207 0.0349"/>
        <joint name="shoulder_pan_joint" pos="0 -0.1807 0" axis="0 1 0"/>
        <geom name="shoulder_column" fromto="0 -0.09 0 0 0 0" size="0.075"/>
        <geom name="shoulder_housing" fromto="0 0 -0.06 0 0 0.176" size="0.075"/>
        <body name="upper_arm_link" pos="-0.6127 0 0">
          <inertial pos="0.38 0 0.158" mass="13.051" diaginertia="0.0235 0.420 0.420"/>
          <joint name="shoulder_lift_joint" pos="0.6127 0 0" axis="0 0 1"/>
          <geom name="upper_arm_tube" fromto="0.6127 0 0.176 0 0 0.176" size="0.06"/>
          <geom name="elbow_housing" fromto="0 0 0.039 0 0 0.176" size="0.06"/>
          <body name="forearm_link" pos="-0.57155 0 0">
            <inertial pos="0.24 0 0.068" mass="3.989" diaginertia="0.00404 0.1106 0.1106"/>
            <joint name="elbow_joint" pos="0.57155 0 0" axis="0 0 1" range="-3.141592653589793 3.141592653589793"/>
            <geom name="forearm_tube" fromto="0.57155 0 0.039 0 0 0.039" size="0.045"/>
            <geom name="wrist_1_housing" fromto="0 0 0.039 0 0 0.174" size="0.045"/>
            <body name="wrist_1_link" pos="0 0 0.17415" axisangle="1 0 0 1.5707963267948966">
              <inertial pos="0 0.007 0.018" mass="2.1" diaginertia="0.0036 0.0036 0.0021"/>
              <joint name="wrist_1_joint" class="ur10e_wrist" pos="0 -0.17415 0" axis="0 1 0"/>
              <geom name="wrist_2_housing" fromto="0 0 -0.02 0 0 0.075" size="0.045"/>
              <body name="wrist_2_link" pos="0 0 0.11985" axisangle="1 0 0 -1.5707963267948966">
                <inertial pos="0 0.007 0.018" mass="1.98" diaginertia="0.0034 0.0034 0.0020"/>
                <joint name="wrist_2_joint" class="ur10e_wrist" pos="0 0.11985 0" axis="0 -1 0"/>
                <geom name="wrist_3_housing" fromto="0 0 -0.045 0 0 0.07" size="0.045"/>
                <body name="wrist_3_link" pos="0 0 0.11655">
                  <inertial pos="0 0 -0.026" mass="0.615" diaginertia="0.00039 0.00039 0.00062"/>
                  <joint name="wrist_3_joint" class="ur10e_wrist" pos="0 0 -0.11655" axis="0 0 1"/>
                  <geom name="flange" type="cylinder" fromto="0 0 -0.03 0 0 0" size="0.045" rgba="0.25 0.27 0.3 1"/>
                  <site name="flange" pos="0 0 0" size="0.01" group="5"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
