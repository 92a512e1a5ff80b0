"""``cnmpc verify``: the verdicts on synthetic rows, and one real run through the CLI."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from cnmpc.bench import verify
from cnmpc.bench.targets import TARGETS, all_hold, verdicts
from cnmpc.bench.verify import VerifyCase, VerifyRow, row_from_metrics, verify_cases
from cnmpc.bench.verify_report import markdown_table, to_markdown
from cnmpc.cli import main
from cnmpc.errors import CnmpcError, InputError
from cnmpc.experiment import run_scenario
from cnmpc.scenarios import builtin_names, get_scenario


def _good(scenario: str, solver: str = "ipopt", plant: str = "kinematic", **kw) -> VerifyRow:
    """A run that meets every target that applies to it."""
    base = {
        "Ts": 0.1,
        "steps": 100,
        "reached": True,
        "position_error_after_1s_m": 1e-4,
        "position_error_final_m": 1e-4,
        "position_violation": 0.0,
        "velocity_violation": 0.0,
        "acceleration_violation": 0.0,
        "jerk_violation": 0.0,
        "max_acceleration_ratio": 0.9,
        "max_jerk_ratio": 1.0,
        "solve_ms_max": 60.0,
        "solve_ms_p99": 40.0,
    }
    return VerifyRow(scenario, solver, plant, **(base | kw))


GOOD = [
    _good("fixed-pose"),
    _good("fixed-pose-obstacles", collision_steps=0, min_clearance_m=0.01),
    _good("mobile-trajectory", "rti", "mujoco", position_error_after_1s_m=0.008),
    _good("mobile-path", path_progress=1.0),
    _good("mobile-trajectory-smooth", position_error_after_1s_m=2.5e-4),
]


def _verdict(rows: list[VerifyRow], words: str):
    (v,) = [v for v in verdicts(rows) if words in v.target]
    return v


def test_every_target_holds_on_good_rows() -> None:
    results = verdicts(GOOD)
    assert len(results) == len(TARGETS)
    assert all(v.ok is True for v in results), results
    assert all_hold(results)
    # The worst passing value is reported: here the one mujoco trajectory run.
    assert "8.000 mm (mobile-trajectory/rti/mujoco)" in _verdict(GOOD, "within 1 cm").detail


@pytest.mark.parametrize(
    ("index", "change", "words", "shown"),
    [
        (0, {"acceleration_violation": 0.5}, "a_max and j_max", "acceleration 0.5"),
        (3, {"jerk_violation": 2.0}, "a_max and j_max", "jerk 2"),
        (0, {"acceleration_violation": None}, "a_max and j_max", "acceleration n/a"),
        (1, {"collision_steps": 3, "min_clearance_m": -0.002}, "no collision", "3 steps"),
        (2, {"position_error_after_1s_m": 0.0101}, "within 1 cm", "10.100 mm"),
        (1, {"reached": False, "position_error_final_m": 0.2}, "reached", "200.000 mm"),
        (3, {"path_progress": 0.9}, "path scenario finished", "progress 0.9000"),
        (4, {"position_error_after_1s_m": 3.1e-4}, "0.3 mm", "0.310 mm"),
        (2, {"solve_ms_max": 100.5}, "longer than Ts", "max 100 ms"),
        (0, {"error": "RuntimeError: boom"}, "completes", "RuntimeError: boom"),
    ],
)
def test_one_violation_fails_its_target(index, change, words, shown) -> None:
    rows = list(GOOD)
    rows[index] = dataclasses.replace(rows[index], **change)
    v = _verdict(rows, words)
    assert v.ok is False
    r = rows[index]
    assert f"{r.scenario}/{r.solver}/{r.plant}: " in v.detail and shown in v.detail
    assert not all_hold(verdicts(rows))


def test_a_step_of_exactly_ts_is_within_the_period() -> None:
    assert _good("fixed-pose", solve_ms_max=100.0).within_period
    assert not _good("fixed-pose", solve_ms_max=100.001).within_period


def test_targets_without_runs_are_not_judged() -> None:
    rows = [_good("fixed-pose")]
    results = verdicts(rows)
    assert _verdict(rows, "within 1 cm").ok is None
    assert _verdict(rows, "path scenario").ok is None
    assert all_hold(results)
    assert "| fixed-pose | ipopt | kinematic | yes | 0.100 | 0.100 | – |" in markdown_table(rows)
    assert "**not run** mobile-trajectory within 1 cm" in to_markdown(rows, results, {})


def test_cases_default_to_every_scenario_backend_and_plant() -> None:
    cases = verify_cases()
    assert len(cases) == len(builtin_names()) * 3 * 2
    assert "mobile-trajectory-smooth" in {c.scenario for c in cases}
    assert verify_cases(["fixed-pose"], ["rti"], ["kinematic"]) == [
        VerifyCase("fixed-pose", "rti", "kinematic")
    ]
    for bad in ((["nope"], None, None), (None, ["nope"], None), (None, None, ["nope"])):
        with pytest.raises(InputError, match=r"unknown .* 'nope'; available: "):
            verify_cases(*bad)


def test_runs_go_plant_by_plant_and_are_tabled_scenario_major() -> None:
    cases = verify_cases(["fixed-pose", "mobile-path"], ["ipopt", "rti"], ["kinematic", "mujoco"])
    order = verify.by_plant(cases)
    assert sorted(order) == sorted(cases)
    assert [c.plant for c in order] == ["kinematic"] * 4 + ["mujoco"] * 4
    rows = [_good(c.scenario, c.solver, c.plant) for c in reversed(order)]
    assert [
        VerifyCase(r.scenario, r.solver, r.plant) for r in verify.in_case_order(rows, cases)
    ] == cases


def test_smooth_scenario_is_mobile_trajectory_with_qa_instead_of_qv() -> None:
    a, b = get_scenario("mobile-trajectory"), get_scenario("mobile-trajectory-smooth")
    wa, wb = a.problem.weights, b.problem.weights
    assert (np.max(wb.Qv), np.min(wb.Qa), np.max(wa.Qa)) == (0.0, 0.1, 0.0)
    for field in dataclasses.fields(wa):
        if field.name not in ("Qv", "Qa"):
            np.testing.assert_array_equal(getattr(wb, field.name), getattr(wa, field.name))
    assert (b.steps, b.problem.Ts, b.problem.horizon) == (a.steps, a.problem.Ts, a.problem.horizon)
    np.testing.assert_array_equal(b.q0, a.q0)
    for t in (0.0, 7.3, 30.0):
        ra, rb = a.problem.task.reference(t), b.problem.task.reference(t)
        np.testing.assert_array_equal(rb.p, ra.p)


def test_cli_runs_one_case_in_a_worker_and_matches_a_direct_run(tmp_path, capsys) -> None:
    out, md = tmp_path / "v.json", tmp_path / "v.md"
    argv = ["verify", "--scenarios", "fixed-pose", "--solvers", "rti", "--plants", "kinematic"]
    assert main([*argv, "--jobs", "2", "--json", str(out), "--markdown", str(md)]) == 0
    stdout = capsys.readouterr().out
    assert "fixed-pose" in stdout and "rti" in stdout and "kinematic" in stdout
    assert "PASS     servo stream within a_max and j_max" in stdout
    data = json.loads(out.read_text())
    assert data["all_hold"] and data["meta"]["cores"] and data["meta"]["date"]
    assert "cnmpc verify --scenarios fixed-pose" in data["meta"]["command"]
    (run,) = data["runs"]
    # The same case run directly, without the worker and the table: the same metrics.
    case = VerifyCase("fixed-pose", "rti", "kinematic")
    direct = row_from_metrics(case, run_scenario(get_scenario("fixed-pose"), "rti").metrics)
    timing = ("solve_ms_max", "solve_ms_p99", "within_period")
    for key, value in dataclasses.asdict(direct).items():
        if key not in timing:
            assert run[key] == pytest.approx(value, abs=1e-12), key
    assert "| fixed-pose | rti | kinematic | yes |" in md.read_text()


def test_cli_exits_1_when_a_target_fails(monkeypatch, capsys) -> None:
    bad = dataclasses.replace(GOOD[1], collision_steps=2, min_clearance_m=-0.003)
    monkeypatch.setattr(verify, "run_cases", lambda cases, jobs, real_time: iter([bad]))
    argv = ["verify", "--scenarios", "fixed-pose-obstacles", "--solvers", "ipopt"]
    assert main([*argv, "--plants", "kinematic"]) == 1
    assert "FAIL     no collision" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--plants", "nope"], "unknown plant 'nope'; available: kinematic, mujoco"),
        (["--solvers", "nope"], "unknown solver 'nope'"),
        (["--scenarios", "nope"], "unknown scenario 'nope'"),
        (["--jobs", "0"], "--jobs must be an integer ≥ 1, got 0"),
    ],
)
def test_cli_bad_input_exits_2(argv, message, capsys) -> None:
    assert main(["verify", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_run_that_raises_is_a_failed_row_not_the_end() -> None:
    row = verify.run_case(VerifyCase("nope", "ipopt", "kinematic"))
    assert "unknown scenario 'nope'" in row.error and np.isnan(row.Ts)
    assert not row.within_period
    assert _verdict([row], "completes").ok is False
    assert (
        "nope/ipopt/kinematic: ScenarioError: unknown scenario"
        in _verdict([row], "completes").detail
    )


@pytest.mark.parametrize(("real_time", "budget"), [(True, 100.0), (False, math.inf)])
def test_a_run_has_a_budget_of_one_sample_time_unless_told_not_to(
    monkeypatch, real_time, budget
) -> None:
    """As on a robot, each step of a verification run gets the scenario's sample time
    (fixed-pose: 0.1 s) as its budget; ``--no-budget`` runs give none."""
    seen = {}

    def fake(scenario, solver, **kwargs):
        seen.update(kwargs)
        raise CnmpcError("stop here")

    monkeypatch.setattr(verify, "run_scenario", fake)
    row = verify.run_case(VerifyCase("fixed-pose", "rti", "kinematic"), real_time=real_time)
    assert row.error == "CnmpcError: stop here"
    assert seen["max_solve_time"] == budget
