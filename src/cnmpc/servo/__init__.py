"""The servo-rate command stream between two controller samples (jerk-limited, via ruckig)."""

from cnmpc.servo.ramp import max_velocity_change
from cnmpc.servo.stream import ServoSegment, ServoStream, servo_samples

__all__ = ["ServoSegment", "ServoStream", "max_velocity_change", "servo_samples"]
