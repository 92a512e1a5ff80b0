"""The servo-rate command stream between two controller samples (jerk-limited, via ruckig)."""

from cnmpc.servo.ramp import max_velocity_change
from cnmpc.servo.stream import SERVO_RATE, ServoSegment, ServoStream, robot_stream, servo_samples

__all__ = [
    "SERVO_RATE",
    "ServoSegment",
    "ServoStream",
    "max_velocity_change",
    "robot_stream",
    "servo_samples",
]
