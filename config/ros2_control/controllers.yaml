# Controllers for urdf/friction_oscillator.urdf (launch/ros2_control.launch.py).
# effort_controller passes an effort command through (publish std_msgs/Float64MultiArray on
# /effort_controller/commands); pid_controller closes a position loop on the effort interface.
controller_manager:
  ros__parameters:
    update_rate: 500  # Hz
    joint_state_broadcaster:
      type: joint_state_broadcaster/JointStateBroadcaster
    effort_controller:
      type: effort_controllers/JointGroupEffortController
    pid_controller:
      type: pid_controller/PidController

effort_controller:
  ros__parameters:
    joints:
      - mass

pid_controller:
  ros__parameters:
    dof_names:
      - mass
    command_interface: effort
    reference_and_state_interfaces:
      - position
    gains:
      mass: {p: 3.0, i: 4.0, d: 6.0, i_clamp_max: 5.0, i_clamp_min: -5.0}
