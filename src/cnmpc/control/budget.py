"""The time budget of one control step [ms].

A simulation waits for its controller, so by default it has no budget and its results do not
depend on the machine's load (``cnmpc run``, ``reproduce``, ``bench``, the tests). A robot does
not wait: ``cnmpc verify`` runs every scenario with a budget of one sample time, as a real-time
loop would, and a controller for a robot should get one (``Controller(max_solve_time=ms)``,
``[controller] max_solve_time``, ``cnmpc run --max-solve-time``). A step that would end later
then stops its solver in time and falls back on the previous plan when it has nothing usable.
``inf`` means no budget, e.g. to override a file's.
"""

from __future__ import annotations

import math

from cnmpc import limits
from cnmpc._validate import in_range


def as_budget(name: str, value: object) -> float | None:
    """``value`` [ms] checked (> 0, or ``inf``); ``None`` and ``inf`` both mean no budget."""
    if value is None:
        return None
    budget = in_range(name, value, limits.SOLVE_BUDGET)
    return None if budget == math.inf else budget
