<?xml version="1.0"?>
<!-- The friction oscillator for ros2_control: a mass on a prismatic joint along the belt (x),
     driven through ros-controls' topic-based hardware interface. sim_node (remapped by
     launch/ros2_control.launch.py) publishes /plant/joint_states and takes the joint's effort
     from /plant/joint_commands.
     State interfaces: position, velocity and effort. The interface's read() sets <joint>/effort
     from every JointState that carries an effort, and the plant's joint_states carry the
     friction force there: without the effort state interface ros2_control throws ("state
     interface not found") and marks the component failed.
     trigger_joint_command_threshold -1: write() publishes the commands only when they differ
     from the states by more than this; 1.1.0 compares every command interface with its state,
     effort too (here the commanded force with the measured friction, which may be equal, e.g.
     a stuck mass holding the force), earlier versions position only (an effort-only joint has
     none): -1 publishes every cycle. -->
<robot name="friction_oscillator">
  <link name="world"/>
  <link name="belt">
    <visual>
      <geometry><box size="4.0 0.4 0.02"/></geometry>
      <material name="belt_grey"><color rgba="0.3 0.3 0.3 1.0"/></material>
    </visual>
  </link>
  <link name="mass">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0.0" ixz="0.0" iyy="0.001" iyz="0.0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.06"/>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
      <material name="mass_blue"><color rgba="0.1 0.3 0.8 1.0"/></material>
    </visual>
  </link>
  <joint name="belt_fixed" type="fixed">
    <parent link="world"/>
    <child link="belt"/>
  </joint>
  <joint name="mass" type="prismatic">
    <parent link="belt"/>
    <child link="mass"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000.0" velocity="10.0"/>
  </joint>
  <ros2_control name="friction_oscillator" type="system">
    <hardware>
      <plugin>joint_state_topic_hardware_interface/JointStateTopicSystem</plugin>
      <param name="joint_commands_topic">/plant/joint_commands</param>
      <param name="joint_states_topic">/plant/joint_states</param>
      <param name="trigger_joint_command_threshold">-1</param>
    </hardware>
    <joint name="mass">
      <command_interface name="effort"/>
      <state_interface name="position"/>
      <state_interface name="velocity"/>
      <state_interface name="effort"/>
    </joint>
  </ros2_control>
</robot>
