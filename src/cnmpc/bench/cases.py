"""Which runs a benchmark makes: scenarios × backends, ipopt always among them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from cnmpc.errors import InputError
from cnmpc.scenarios import get_scenario, paper_scenario_names
from cnmpc.scenarios.scenario import Scenario
from cnmpc.solvers import available_backends

#: The backend every other one is compared with, run in the same benchmark.
REFERENCE = "ipopt"

#: Built-ins measured by default after the paper's eight: those with a speed target of their
#: own (issue 13: rti within 2 ms per step on ``panda-self-collision``).
EXTRA_SCENARIOS = ("panda-self-collision",)


@dataclass(frozen=True, eq=False)
class BenchCase:
    """One closed-loop run to measure.

    Attributes:
        group: ``"scenarios"``, ``"horizon"`` or ``"obstacles"`` (which table it belongs to).
        scenario: what to run (possibly with its horizon or obstacles changed).
        solver: backend name.
        steps: control steps, ``None`` for the scenario's whole duration.
    """

    group: str
    scenario: Scenario
    solver: str
    steps: int | None = None

    @property
    def obstacle_points(self) -> int:
        """Obstacle points at t = 0 (0 when the scenario has none)."""
        obs = self.scenario.obstacles
        return 0 if obs is None else len(obs(0.0))


def resolve_scenarios(names: Sequence[str] | None) -> list[str]:
    """``names`` checked against the built-ins (the paper's eight and
    :data:`EXTRA_SCENARIOS` when ``None``), duplicates removed."""
    if not names:
        return [*paper_scenario_names(), *EXTRA_SCENARIOS]
    out = list(dict.fromkeys(names))
    for name in out:
        get_scenario(name)  # raises ScenarioError naming the built-ins
    return out


def resolve_solvers(names: Sequence[str] | None) -> list[str]:
    """``names`` checked against the registry (all registered when ``None``), with
    :data:`REFERENCE` first and always included: ratios need it from the same run."""
    known = available_backends()
    wanted = list(dict.fromkeys(names)) if names else known
    for name in wanted:
        if name not in known:
            raise InputError(f"unknown solver {name!r}; available: {', '.join(known)}")
    return [REFERENCE, *(s for s in wanted if s != REFERENCE)]


def scenario_cases(
    names: Sequence[str], solvers: Sequence[str], steps: int | None = None
) -> list[BenchCase]:
    """Every scenario with every solver, scenario by scenario."""
    return [
        BenchCase("scenarios", get_scenario(name), solver, steps)
        for name in names
        for solver in solvers
    ]
