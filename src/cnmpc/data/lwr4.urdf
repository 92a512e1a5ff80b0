<?xml version="1.0"?>
<!--
  KUKA LWR IV, kinematics only: equivalent to cnmpc.robots.lwr4() (standard DH, a = 0,
  d = 0.3105, 0, 0.40, 0, 0.39, 0, 0.078 m; alpha = pi/2, -pi/2, -pi/2, pi/2, pi/2, -pi/2, 0).

  Frame "linkI" is exactly the DH frame I. The DH step Rz(q) Tz(d) Rx(alpha) is written as
  origin = Tz(d) Rx(alpha) (xyz="0 0 d", rpy="alpha 0 0"), followed by a rotation by q about
  the previous DH z axis expressed in the new frame, Rx(-alpha) z = (0, sin alpha, cos alpha).
  "base_link" is the DH frame 0; the end effector is "link7" (flange, no tool offset).

  Position limits: +-170 deg (joints 1, 3, 5, 7) and +-120 deg (joints 2, 4, 6); velocity
  limits 110, 110, 128, 128, 204, 184, 184 deg/s; both in SI units below. The effort limits
  [N m] are the manufacturer's torque ratings and are not used by cnmpc. No inertias or meshes.
-->
<robot name="lwr4">
  <link name="base_link"/>
  <link name="link1"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.3105" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- +-170 deg, 110 deg/s -->
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="1.9198621771937625" effort="176"/>
  </joint>
  <link name="link2"/>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 -1 0"/>
    <!-- +-120 deg, 110 deg/s -->
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="1.9198621771937625" effort="176"/>
  </joint>
  <link name="link3"/>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.4" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 -1 0"/>
    <!-- +-170 deg, 128 deg/s -->
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="2.234021442552742" effort="100"/>
  </joint>
  <link name="link4"/>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- +-120 deg, 128 deg/s -->
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="2.234021442552742" effort="100"/>
  </joint>
  <link name="link5"/>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.39" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 1 0"/>
    <!-- +-170 deg, 204 deg/s -->
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="3.5604716740684323" effort="100"/>
  </joint>
  <link name="link6"/>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 -1 0"/>
    <!-- +-120 deg, 184 deg/s -->
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="3.2114058236695664" effort="38"/>
  </joint>
  <link name="link7"/>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <!-- +-170 deg, 184 deg/s -->
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="3.2114058236695664" effort="38"/>
  </joint>
</robot>
