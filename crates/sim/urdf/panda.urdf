<?xml version="1.0"?>
<!-- The Franka Emika Panda with its hand, written for robocook-sim from Franka's published kinematics (the modified
     Denavit-Hartenberg parameters and joint limits of the Franka Control Interface documentation, as in
     franka_description): joint origins, axes, position and velocity limits are Franka's; the collision shapes are
     our own primitive approximations (a cylinder with spherical ends per link segment, boxes for the hand and
     fingers), and the masses are rounded published link masses with unit-free placeholder inertias, since the
     cell drives the arm kinematically. Fingertip (TCP) frame: 0.1034 m along the flange's z, turned -45 degrees. -->
<robot name="panda">
  <link name="panda_link0">
    <inertial><origin xyz="0 0 0"/><mass value="3.06"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.0000 0.0000 0.0850" rpy="-0.000000 0.000000 0"/><geometry><cylinder radius="0.08" length="0.1100"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 0.0300"/><geometry><sphere radius="0.08"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 0.1400"/><geometry><sphere radius="0.08"/></geometry></collision>
  </link>
  <link name="panda_link1">
    <inertial><origin xyz="0 0 0"/><mass value="2.34"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.0000 0.0000 -0.1050" rpy="-0.000000 0.000000 0"/><geometry><cylinder radius="0.06" length="0.1700"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 -0.1900"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 -0.0200"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="panda_link2">
    <inertial><origin xyz="0 0 0"/><mass value="2.36"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.0000 -0.1250 0.0000" rpy="1.570796 0.000000 0"/><geometry><cylinder radius="0.06" length="0.2500"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 0.0000"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0.0000 -0.2500 0.0000"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="panda_link3">
    <inertial><origin xyz="0 0 0"/><mass value="2.38"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.0000 0.0000 -0.0350" rpy="-0.000000 0.000000 0"/><geometry><cylinder radius="0.06" length="0.0700"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 -0.0700"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 0.0000"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0.0413 0.0000 0.0000" rpy="-0.000000 1.570796 0"/><geometry><cylinder radius="0.055" length="0.0825"/></geometry></collision>
  </link>
  <link name="panda_link4">
    <inertial><origin xyz="0 0 0"/><mass value="2.43"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="-0.0413 0.0450 0.0000" rpy="-0.828849 -1.570796 0"/><geometry><cylinder radius="0.06" length="0.1221"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 0.0000"/><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="-0.0825 0.0900 0.0000"/><geometry><sphere radius="0.06"/></geometry></collision>
  </link>
  <link name="panda_link5">
    <inertial><origin xyz="0 0 0"/><mass value="3.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.0000 0.0200 -0.1450" rpy="-0.000000 0.000000 0"/><geometry><cylinder radius="0.055" length="0.2300"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0200 -0.2600"/><geometry><sphere radius="0.055"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0200 -0.0300"/><geometry><sphere radius="0.055"/></geometry></collision>
  </link>
  <link name="panda_link6">
    <inertial><origin xyz="0 0 0"/><mass value="1.47"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.0440 0.0000 0.0000" rpy="-0.000000 1.570796 0"/><geometry><cylinder radius="0.05" length="0.0880"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 0.0000"/><geometry><sphere radius="0.05"/></geometry></collision>
    <collision><origin xyz="0.0880 0.0000 0.0000"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="panda_link7">
    <inertial><origin xyz="0 0 0"/><mass value="0.45"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.0000 0.0000 0.0400" rpy="-0.000000 0.000000 0"/><geometry><cylinder radius="0.05" length="0.0800"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 0.0000"/><geometry><sphere radius="0.05"/></geometry></collision>
    <collision><origin xyz="0.0000 0.0000 0.0800"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <link name="panda_link8">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="panda_hand">
    <inertial><origin xyz="0 0 0"/><mass value="0.73"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.029"/><geometry><box size="0.06 0.2 0.058"/></geometry></collision>
  </link>
  <link name="panda_leftfinger">
    <inertial><origin xyz="0 0 0"/><mass value="0.015"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0.01 0.027"/><geometry><box size="0.02 0.02 0.054"/></geometry></collision>
  </link>
  <link name="panda_rightfinger">
    <inertial><origin xyz="0 0 0"/><mass value="0.015"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 -0.01 0.027"/><geometry><box size="0.02 0.02 0.054"/></geometry></collision>
  </link>
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/><child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0.0000000000 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87"/>
  </joint>
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/><child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" velocity="2.175" effort="87"/>
  </joint>
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/><child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87"/>
  </joint>
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/><child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" velocity="2.175" effort="87"/>
  </joint>
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/><child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12"/>
  </joint>
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/><child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" velocity="2.61" effort="12"/>
  </joint>
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/><child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963268 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12"/>
  </joint>
  <joint name="panda_joint8" type="fixed"><parent link="panda_link7"/><child link="panda_link8"/><origin xyz="0 0 0.107" rpy="0 0 0"/></joint>
  <joint name="panda_hand_joint" type="fixed"><parent link="panda_link8"/><child link="panda_hand"/><origin xyz="0 0 0" rpy="0 0 -0.7853981634"/></joint>
  <joint name="panda_finger_joint1" type="prismatic"><parent link="panda_hand"/><child link="panda_leftfinger"/><origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="0.0" upper="0.04" velocity="0.2" effort="100"/></joint>
  <joint name="panda_finger_joint2" type="prismatic"><parent link="panda_hand"/><child link="panda_rightfinger"/><origin xyz="0 0 0.0584" rpy="0 0 0"/><axis xyz="0 -1 0"/><limit lower="0.0" upper="0.04" velocity="0.2" effort="100"/><mimic joint="panda_finger_joint1"/></joint>
</robot>
