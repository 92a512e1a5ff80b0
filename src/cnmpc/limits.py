"""The physically meaningful range of every length, weight and time cnmpc accepts, in one place.

Finite but absurd values (``d_min = 1e308``, a pose at 1e308 m) pass a finiteness check and then
overflow deep inside the transcription or SciPy. The Python API (:mod:`cnmpc._validate`, the
dataclasses) and the scenario-file schema (:mod:`cnmpc.scenarios.files.schema`) both check
against these ranges, so a bad value fails at once with its name and the allowed range.

The bounds are generous: several orders of magnitude beyond any manipulator, but far enough
from float overflow that squares and sums of them stay finite.
"""

from __future__ import annotations

import math
from typing import NamedTuple


class Range(NamedTuple):
    """The closed interval ``[low, high]``, or ``(low, high]`` when ``open_low``.

    Attributes:
        low: least value.
        high: greatest value.
        unit: shown in messages, e.g. ``"m"``.
        open_low: ``low`` itself is excluded.
        infinite: ``+inf`` is allowed too (it means "none", e.g. no time budget).
    """

    low: float
    high: float
    unit: str = ""
    open_low: bool = False
    infinite: bool = False

    def contains(self, value: float) -> bool:
        """True if ``value`` is a finite number in the range (or ``+inf``, if allowed)."""
        if self.infinite and value == math.inf:
            return True
        if not math.isfinite(value) or value > self.high:
            return False
        return value > self.low if self.open_low else value >= self.low

    def text(self) -> str:
        """The range as ``(0, 100] m`` (``(0, 100] ms, or inf`` when infinite)."""
        lo = "(" if self.open_low else "["
        unit = f" {self.unit}" if self.unit else ""
        return f"{lo}{self.low:g}, {self.high:g}]{unit}" + (", or inf" if self.infinite else "")


#: Positions, offsets, DH lengths and angles, joint positions, quaternion entries [m, rad, deg].
COORDINATE = Range(-1e4, 1e4, "m or rad")
#: Minimum distances of test points [m]; the barrier divides by barrier_margin·d_min².
D_MIN = Range(1e-4, 100.0, "m")
#: Room for a plant's tracking error added to every minimum distance (``tracking_margin``).
ROOM = Range(0.0, 1.0, "m")
#: Cost weights, barrier weights and penalty weights (≥ 0).
WEIGHT = Range(0.0, 1e12)
#: Weights that must be > 0 (the barrier weight c, the slack penalty).
POSITIVE_WEIGHT = Range(0.0, 1e12, open_low=True)
#: Velocity limits and speeds [m/s or rad/s] (> 0).
VELOCITY = Range(0.0, 1e3, "m/s or rad/s", open_low=True)
#: Speeds that may be zero (the least path speed, obstacle velocity components in magnitude).
SPEED = Range(0.0, 1e3, "m/s or rad/s")
#: Obstacle-point velocity components [m/s].
VELOCITY_COMPONENT = Range(-1e3, 1e3, "m/s")
#: The NMPC sample time Ts [s].
SAMPLE_TIME = Range(1e-4, 10.0, "s")
#: The prediction horizon [steps].
HORIZON = Range(1, 1000, "steps")
#: Run durations [s] (> 0); about 11.6 days.
DURATION = Range(0.0, 1e6, "s", open_low=True)
#: Time stamps [s] of trajectories and of controller steps (a clock's epoch time fits).
TIME = Range(-1e10, 1e10, "s")
#: Tolerances and lengths that must be > 0 [m or rad].
TOLERANCE = Range(0.0, 1e4, "m or rad", open_low=True)
#: Sphere pairs, or spheres per primitive, passed to the solver per stage.
SLOTS = Range(1, 1000)
#: Obstacle points per test point passed to the solver (K); 0: the controller takes no points.
POINT_SLOTS = Range(0, 1000)
#: The barrier's continuation threshold, a fraction of d_min² (the barrier divides by it).
BARRIER_MARGIN = Range(1e-3, 1.0)
#: Time budgets of one controller step [ms] (> 0; inf: no budget).
SOLVE_BUDGET = Range(0.0, 1e6, "ms", open_low=True, infinite=True)
#: Acceleration limits [rad/s² or m/s²] (> 0).
ACCELERATION = Range(0.0, 1e6, "rad/s² or m/s²", open_low=True)
#: Jerk limits [rad/s³ or m/s³] (> 0).
JERK = Range(0.0, 1e9, "rad/s³ or m/s³", open_low=True)
#: Servo rates of the command stream [Hz].
SERVO_RATE = Range(1.0, 1e5, "Hz")
