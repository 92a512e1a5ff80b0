"""``cnmpc run NAME|FILE.toml``: one scenario in closed loop, with its outputs written."""

from __future__ import annotations

import argparse
from pathlib import Path

from cnmpc import limits
from cnmpc._validate import in_range
from cnmpc.errors import CnmpcError


def register(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    run = sub.add_parser("run", help="run one scenario in closed loop and write its outputs")
    run.add_argument(
        "name", help="a built-in scenario (see `cnmpc scenarios`) or a scenario file FILE.toml"
    )
    run.add_argument("--out", type=Path, default=None, help="output directory [out/NAME]")
    run.add_argument("--solver", default=None, help="solver backend [the scenario's]")
    run.add_argument(
        "--steps", type=int, default=None, help="number of control steps [whole scenario]"
    )
    run.add_argument(
        "--codegen",
        action="store_true",
        help="solver functions as compiled C, cached in $CNMPC_CACHE_DIR or ~/.cache/cnmpc "
        "(the first build can take minutes)",
    )
    run.add_argument(
        "--plant",
        choices=("kinematic", "mujoco"),
        default="kinematic",
        help="what is driven: the controller's own model, or MuJoCo physics [kinematic]",
    )
    run.add_argument(
        "--noise", type=float, default=0.0, help="measurement noise std [rad or m] [0]"
    )
    run.add_argument(
        "--delay",
        type=int,
        nargs="?",
        const=1,
        default=0,
        help="command delay [samples]; --delay alone is 1 [0]",
    )
    run.add_argument("--seed", type=int, default=0, help="seed of the measurement noise [0]")
    run.add_argument(
        "--compensate",
        action="store_true",
        help="plan from the predicted state, for commands --delay samples late",
    )
    run.add_argument(
        "--servo-rate",
        type=float,
        default=None,
        help="rate of the jerk-limited set-point stream sent to the plant [Hz] [the "
        "scenario's, 1000]",
    )
    run.add_argument(
        "--max-solve-time",
        type=float,
        default=None,
        metavar="MS",
        help="time budget per step [ms]: a later solution is discarded for the previous plan, "
        "as on a robot; inf: none [the scenario's, none]",
    )
    run.add_argument(
        "--tracking-margin",
        type=float,
        default=None,
        metavar="M",
        help="room for the plant's tracking error [m]: every minimum distance is planned and "
        "guarded larger by it [the scenario's, else the plant's: mujoco 0.001, kinematic 0]",
    )
    run.add_argument("--view", action="store_true", help="show the run live in a 3-D viewer")
    run.add_argument("--view-host", default="127.0.0.1", help="address of the viewer [127.0.0.1]")
    run.add_argument(
        "--view-port", type=int, default=8080, help="port of the viewer [8080, or the next free]"
    )
    return run


def run(args: argparse.Namespace) -> int:
    from cnmpc.experiment import run_scenario, write_outputs
    from cnmpc.scenarios import resolve_scenario
    from cnmpc.servo import servo_samples
    from cnmpc.sim.plants import PlantSpec, make_plant
    from cnmpc.solvers import available_backends
    from cnmpc.ui import progress, summary

    scenario = resolve_scenario(args.name)
    if args.solver is not None and args.solver not in available_backends():
        raise CnmpcError(
            f"unknown solver {args.solver!r}; available: {', '.join(available_backends())}"
        )
    if args.steps is not None and args.steps < 1:
        raise CnmpcError(f"--steps must be an integer ≥ 1, got {args.steps}")
    steps = args.steps or scenario.steps
    out = args.out or Path("out") / scenario.name
    if args.compensate and not args.delay:
        raise CnmpcError("--compensate needs a command delay: add --delay [N]")
    spec = PlantSpec(args.plant, noise=args.noise, delay=args.delay, seed=args.seed)
    plant = make_plant(spec, scenario.problem.robot)  # before the solver build: fail early
    servo_rate = scenario.servo_rate if args.servo_rate is None else args.servo_rate
    servo_samples(scenario.problem.Ts, servo_rate)
    if args.max_solve_time is not None:
        in_range("--max-solve-time", args.max_solve_time, limits.SOLVE_BUDGET)
    if args.tracking_margin is not None:
        in_range("--tracking-margin", args.tracking_margin, limits.ROOM)
    view = None
    if args.view:
        from cnmpc.viz.live import view_scenario

        view = view_scenario(scenario, args.view_host, args.view_port)
    with progress(f"{scenario.name}", steps) as advance:

        def on_step(k: int, cmd: object) -> None:
            advance()
            if view is not None:
                view[1](k, cmd)

        result = run_scenario(
            scenario,
            args.solver,
            steps,
            solver_options={"codegen": True} if args.codegen else None,
            on_step=on_step,
            plant=plant,
            compensate_delay=args.delay if args.compensate else 0,
            servo_rate=servo_rate,
            max_solve_time=args.max_solve_time,
            tracking_margin=args.tracking_margin,
            # A file's path, so that `cnmpc replay` finds the file again (not just its name).
            source=str(Path(args.name).resolve()) if args.name.endswith(".toml") else None,
        )
    write_outputs(result, out)
    summary(result.metrics, out)
    if view is not None:
        print(f"the run stays in the viewer at {view[0].url} (Ctrl-C to stop)")
        view[0].wait()
    return 0
