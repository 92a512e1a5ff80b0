"""``cnmpc bench`` through the CLI: a tiny run, ratios from the same run, bad options."""

from __future__ import annotations

import dataclasses
import importlib
import json
import time

import numpy as np
import pytest

from cnmpc.cli import main
from cnmpc.control import Command
from cnmpc.solvers import registry
from cnmpc.solvers.ipopt import IpoptBackend

SLEEP_S = 0.004


class _SlowIpopt(IpoptBackend):
    """IPOPT with a fixed delay per solve and reported build/load times: a stand-in backend."""

    name = "slow"

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.build_time_s, self.load_time_s = 1.25, 0.5

    def solve(self, *args, **kwargs):
        time.sleep(SLEEP_S)
        return super().solve(*args, **kwargs)


@pytest.fixture
def slow_backend(monkeypatch):
    monkeypatch.setitem(
        registry.BACKENDS, "slow", lambda tr, opts: _SlowIpopt(tr, {"sb": "yes", **(opts or {})})
    )


def test_tiny_run_writes_json_and_markdown(tmp_path, capsys):
    out, md = tmp_path / "b.json", tmp_path / "docs" / "benchmarks.md"
    code = main(
        [
            "bench",
            "--scenarios",
            "fixed-pose,mobile-trajectory",
            "--solvers",
            "ipopt",
            "--steps",
            "5",
            "--json",
            str(out),
            "--markdown",
            str(md),
        ]
    )
    assert code == 0
    data = json.loads(out.read_text())
    rows = data["rows"]
    assert [(r["scenario"], r["solver"]) for r in rows] == [
        ("fixed-pose", "ipopt"),
        ("mobile-trajectory", "ipopt"),
    ]
    for r in rows:
        assert r["steps"] == 5 and r["error"] is None
        assert r["ratio_to_ipopt"] == 1.0
        assert 0 < r["solve_ms_median"] <= r["solve_ms_p95"] <= r["solve_ms_p99"]
        assert r["solve_ms_p99"] <= r["solve_ms_max"]
        assert r["build_s"] > 0 and r["iterations_max"] >= 1
        assert r["min_clearance_m"] is None  # no obstacles in either
    assert data["meta"]["cores"] >= 1 and data["meta"]["command"].startswith("cnmpc bench")
    text = md.read_text()
    assert "## Paper scenarios" in text and "| fixed-pose | ipopt | 10 | 0 | 5 |" in text
    assert "Paper scenarios: time per step" in capsys.readouterr().out


def _spy_steps(monkeypatch, edit=None):
    """Record every Command the benchmark sees (after ``edit``, if given)."""
    measure_mod = importlib.import_module("cnmpc.bench.measure")
    seen: list[Command] = []
    real = measure_mod.run_scenario

    def spy(scenario, solver, *args, on_step=None, **kw):
        def record(k, cmd):
            cmd = edit(solver, cmd) if edit else cmd
            seen.append(cmd)
            on_step(k, cmd)

        return real(scenario, solver, *args, on_step=record, **kw)

    monkeypatch.setattr(measure_mod, "run_scenario", spy)
    return seen


def test_ratios_come_from_ipopt_in_the_same_run(tmp_path, slow_backend, monkeypatch):
    # The stand-in backend also reports a feedback time and its compiled calls' time, as
    # rti does; the step's Python is what is left after those and the kernels.
    _spy_steps(
        monkeypatch,
        lambda solver, cmd: (
            dataclasses.replace(
                cmd,
                feedback_time_ms=0.25,
                compiled_time_ms=cmd.solve_time_ms - 0.125 - 0.0625,
                kernel_time_ms=0.0625,
            )
            if solver == "slow"
            else cmd
        ),
    )
    out = tmp_path / "b.json"
    argv = ["bench", "--scenarios", "fixed-pose", "--solvers", "slow", "--steps", "6"]
    assert main([*argv, "--json", str(out)]) == 0
    rows = {r["solver"]: r for r in json.loads(out.read_text())["rows"]}
    assert set(rows) == {"ipopt", "slow"}  # ipopt added by itself
    ip, slow = rows["ipopt"], rows["slow"]
    assert slow["ratio_to_ipopt"] == pytest.approx(slow["solve_ms_median"] / ip["solve_ms_median"])
    assert slow["solve_ms_median"] >= ip["solve_ms_median"] * 0.5 + SLEEP_S * 1e3 * 0.9
    assert (slow["backend_build_s"], slow["load_s"]) == (1.25, 0.5)
    assert (ip["backend_build_s"], ip["load_s"]) == (0.0, 0.0)
    assert slow["feedback_ms_median"] == 0.25 and slow["feedback_ms_max"] == 0.25
    assert ip["feedback_ms_median"] is None
    assert slow["python_ms_median"] == pytest.approx(0.125) and ip["python_ms_median"] is None
    assert slow["kernel_ms_median"] == pytest.approx(0.0625) and ip["kernel_ms_median"] is None
    # Same trajectory: the delay changes nothing but time.
    assert slow["position_error_final_m"] == pytest.approx(ip["position_error_final_m"], rel=1e-6)


def test_first_step_is_reported_apart(tmp_path, monkeypatch):
    """The percentiles are over steps 2.. and 'first' is step 1, checked on the step times
    the controller returned."""
    seen = _spy_steps(monkeypatch)
    out = tmp_path / "b.json"
    argv = ["bench", "--scenarios", "fixed-pose", "--steps", "8", "--json", str(out)]
    assert main([*argv, "--solvers", "ipopt"]) == 0
    (row,) = json.loads(out.read_text())["rows"]
    ms = np.array([cmd.solve_time_ms for cmd in seen])
    assert row["solve_ms_first"] == ms[0]
    med, p95, p99 = np.percentile(ms[1:], [50, 95, 99])
    assert (row["solve_ms_median"], row["solve_ms_p95"], row["solve_ms_p99"]) == pytest.approx(
        (med, p95, p99)
    )
    assert row["solve_ms_max"] == ms[1:].max()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--steps", "0"], "--steps must be an integer ≥ 1, got 0"),
        (["--steps", "two"], "invalid int value"),
        (["--sweep", "width"], "invalid choice: 'width'"),
        (["--scenarios", "nope"], "unknown scenario 'nope'"),
        (["--solvers", "nope"], "unknown solver 'nope'"),
        (["--json", "."], "--json must be a file path"),
        (["--markdown", "{file}/x.md"], "--markdown: cannot write"),
        (["--pause-ms", "-1"], "--pause-ms must be in [0, 1000] ms, got -1"),
        (["--pause-ms", "nan"], "--pause-ms must be in [0, 1000] ms, got nan"),
    ],
)
def test_bad_options_exit_2_with_one_line(argv, message, tmp_path, capsys):
    (tmp_path / "file").write_text("not a directory")
    argv = [a.format(file=tmp_path / "file") for a in argv]
    # A tiny run around the bad option, in case it were accepted (later options win).
    tiny = ["--scenarios", "fixed-pose", "--solvers", "ipopt", "--steps", "1"]
    try:
        code = main(["bench", *tiny, *argv])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("cnmpc: error:") and message in err


def test_a_pause_between_steps_is_slept_and_in_the_command(tmp_path):
    """--pause-ms sleeps between the control steps of every run (the step times then start
    cold, as in a loop that waits for its cycle) and is part of the reproducing command."""
    out = tmp_path / "b.json"
    argv = ["bench", "--scenarios", "fixed-pose", "--solvers", "rti", "--steps", "5"]
    t0 = time.perf_counter()
    assert main([*argv, "--pause-ms", "40", "--json", str(out)]) == 0
    wall = time.perf_counter() - t0
    data = json.loads(out.read_text())
    assert {r["solver"] for r in data["rows"]} == {"ipopt", "rti"}
    assert wall >= 2 * 5 * 0.040  # two runs of five paused steps
    assert "--pause-ms 40" in data["meta"]["command"]


def test_default_scenarios_are_the_papers_and_the_self_collision_target():
    from cnmpc.bench import resolve_scenarios
    from cnmpc.scenarios import paper_scenario_names

    names = resolve_scenarios(None)
    assert names[:8] == paper_scenario_names() and names[8:] == ["panda-self-collision"]
