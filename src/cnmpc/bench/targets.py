"""Issue 12's targets, judged on the rows of ``cnmpc verify``: one verdict per target.

A target holds when every run it applies to passes; it is ``None`` (not judged) when none of
the runs it applies to was made (e.g. ``--scenarios fixed-pose`` judges no path scenario).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from cnmpc.bench.verify import VerifyRow

#: mobile-trajectory stays within this after the first second (the paper's result) [m].
TRAJECTORY_TOL = 0.01
#: With Qa and no Qv (mobile-trajectory-smooth) it stays within this [m].
SMOOTH_TRAJECTORY_TOL = 3e-4
#: A path counts as finished at this fraction of its length (as metrics' ``reached``).
PATH_FINISHED = 0.999
REACHED_SCENARIOS = ("fixed-pose", "fixed-pose-obstacles")


@dataclass(frozen=True)
class Verdict:
    """Whether one target holds.

    Attributes:
        target: what is required, in words.
        ok: ``True`` when every run it applies to passes, ``False`` when one fails, ``None``
            when no run it applies to was made.
        runs: how many runs it was judged on.
        detail: the failing runs and by how much, or the worst passing value.
    """

    target: str
    ok: bool | None
    runs: int
    detail: str


def _mm(x: float | None) -> str:
    return "n/a" if x is None else f"{1e3 * x:.3f} mm"


def _num(x: float | None) -> str:
    return "n/a" if x is None else f"{x:.3g}"


@dataclass(frozen=True)
class Target:
    """A requirement on some runs.

    Attributes:
        name: what is required, in words.
        applies: which rows it is judged on.
        passes: whether one row meets it.
        value: what is reported of a row (failing ones, or the worst passing one).
        worst: sort key of a row, largest worst (``None``: report only failures).
    """

    name: str
    applies: Callable[[VerifyRow], bool]
    passes: Callable[[VerifyRow], bool]
    value: Callable[[VerifyRow], str]
    worst: Callable[[VerifyRow], float] | None = None

    def judge(self, rows: Sequence[VerifyRow]) -> Verdict:
        mine = [r for r in rows if self.applies(r) and not r.error]
        errors = [r for r in rows if self.applies(r) and r.error]
        if not mine and not errors:
            return Verdict(self.name, None, 0, "no run")
        failed = [r for r in mine if not self.passes(r)]
        if failed or errors:
            parts = [f"{_label(r)}: {self.value(r)}" for r in failed]
            parts += [f"{_label(r)}: {r.error[:120]}" for r in errors]
            return Verdict(self.name, False, len(mine) + len(errors), "; ".join(parts))
        detail = f"all {len(mine)} pass"
        if self.worst is not None:
            w = max(mine, key=self.worst)
            detail += f"; worst {self.value(w)} ({_label(w)})"
        return Verdict(self.name, True, len(mine), detail)


def _label(r: VerifyRow) -> str:
    return f"{r.scenario}/{r.solver}/{r.plant}"


def _every(r: VerifyRow) -> bool:
    return True


def _zero(x: float | None) -> bool:
    return x is not None and x == 0.0


def _or0(x: float | None) -> float:
    return 0.0 if x is None else x


def _slowest(r: VerifyRow) -> float:
    return _or0(r.solve_ms_max) / (1e3 * r.Ts)


def _after_1s(r: VerifyRow) -> float:
    return _or0(r.position_error_after_1s_m)


TARGETS: tuple[Target, ...] = (
    Target(
        "every run completes (no exception)",
        _every,
        lambda r: not r.error,
        lambda r: r.error,
    ),
    Target(
        "servo stream within a_max and j_max (acceleration and jerk violation 0)",
        _every,
        lambda r: _zero(r.acceleration_violation) and _zero(r.jerk_violation),
        lambda r: (
            f"acceleration {_num(r.acceleration_violation)}, jerk {_num(r.jerk_violation)}, "
            f"ratios {_num(r.max_acceleration_ratio)}, {_num(r.max_jerk_ratio)}"
        ),
        lambda r: max(_or0(r.max_acceleration_ratio), _or0(r.max_jerk_ratio)),
    ),
    Target(
        "no collision (collision_steps 0)",
        lambda r: r.collision_steps is not None,
        lambda r: r.collision_steps == 0,
        lambda r: f"{r.collision_steps} steps, min clearance {_mm(r.min_clearance_m)}",
        lambda r: -_or0(r.min_clearance_m),
    ),
    Target(
        f"mobile-trajectory within {1e2 * TRAJECTORY_TOL:g} cm after 1 s",
        lambda r: r.scenario == "mobile-trajectory",
        lambda r: _after_1s(r) <= TRAJECTORY_TOL and r.position_error_after_1s_m is not None,
        lambda r: _mm(r.position_error_after_1s_m),
        _after_1s,
    ),
    Target(
        "fixed-pose and fixed-pose-obstacles reached",
        lambda r: r.scenario in REACHED_SCENARIOS,
        lambda r: r.reached,
        lambda r: f"not reached, final error {_mm(r.position_error_final_m)}",
    ),
    Target(
        "every path scenario finished",
        lambda r: r.path_progress is not None,
        lambda r: _or0(r.path_progress) >= PATH_FINISHED,
        lambda r: f"progress {_or0(r.path_progress):.4f}",
        lambda r: -_or0(r.path_progress),
    ),
    Target(
        f"Qa, no Qv: mobile-trajectory-smooth within {1e3 * SMOOTH_TRAJECTORY_TOL:g} mm after 1 s",
        lambda r: r.scenario == "mobile-trajectory-smooth",
        lambda r: (
            r.position_error_after_1s_m is not None
            and r.position_error_after_1s_m <= SMOOTH_TRAJECTORY_TOL
        ),
        lambda r: _mm(r.position_error_after_1s_m),
        _after_1s,
    ),
    Target(
        "no step longer than Ts (solve_time_ms.max ≤ Ts)",
        _every,
        lambda r: r.within_period,
        lambda r: f"max {_num(r.solve_ms_max)} ms, Ts {1e3 * r.Ts:g} ms",
        _slowest,
    ),
)


def verdicts(rows: Sequence[VerifyRow]) -> list[Verdict]:
    """One verdict per target of :data:`TARGETS`, in order."""
    return [t.judge(rows) for t in TARGETS]


def all_hold(results: Sequence[Verdict]) -> bool:
    """No target failed (targets with no run do not count)."""
    return all(v.ok is not False for v in results)
