"""Does the data fit the model? A ROS-free check of the armature equation against the model's motor.

electrical.py keeps a running least-squares fit of each wheel's armature equation; check.py compares it
with the model's R_a and back-emf constant and flags a mismatch beyond the noise and a relative
tolerance; signals.py feeds it from a simulated run or a bag; live.py from the estimator node's samples
(docs/plant_mismatch.md, "Noticing a wrong model").
"""
