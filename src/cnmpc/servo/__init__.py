"""The servo-rate command stream between two controller samples (jerk-limited, via ruckig)."""

from cnmpc.servo.ramp import max_velocity_change

__all__ = ["max_velocity_change"]
