"""Offline calibration of the model from bags of a robot with a known payload (`evarobot calibrate`).

ROS-free (numpy only): data.py reads a bag's wheel signals and pose reference, electrical.py,
mechanical.py and geometry.py fit the armature, wheel-torque and odometry equations by least squares,
result.py turns the fits into a `--params` file and a report (docs/calibration.md).
"""
