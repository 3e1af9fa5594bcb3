"""The robot's description for viewers and ROS tools (URDF)."""
