"""evarobot_lowlevel: DC-motor differential-drive robot, per-wheel PI, payload/inertia estimation."""

__version__ = '0.1.0'
