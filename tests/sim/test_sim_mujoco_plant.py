"""The plant registry, noise and delay, and the MuJoCo plant in closed loop and on the CLI."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from cnmpc import robots
from cnmpc.cli import main
from cnmpc.errors import BackendUnavailableError, InputError
from cnmpc.experiment import run_scenario
from cnmpc.scenarios import get_scenario
from cnmpc.scenarios.paper import MOBILE_Q0
from cnmpc.sim import KinematicPlant
from cnmpc.sim.mujoco_plant import MujocoPlant
from cnmpc.sim.plants import (
    ImperfectPlant,
    PlantSpec,
    available_plants,
    make_plant,
    plant_label,
    tracking_margin,
)


def test_registry_names_and_specs() -> None:
    robot = robots.lwr4()
    assert available_plants() == ["kinematic", "mujoco"]
    assert isinstance(make_plant("kinematic", robot), KinematicPlant)
    assert isinstance(make_plant("mujoco", robot), MujocoPlant)
    wrapped = make_plant(PlantSpec("mujoco", noise=1e-3, delay=1), robot)
    assert isinstance(wrapped, ImperfectPlant) and isinstance(wrapped.plant, MujocoPlant)
    assert plant_label(wrapped) == "mujoco, noise 0.001, delay 1"
    assert plant_label(None) == plant_label(KinematicPlant()) == "kinematic"
    with pytest.raises(InputError, match="unknown plant 'gazebo'; available: kinematic, mujoco"):
        PlantSpec("gazebo")
    with pytest.raises(InputError, match="noise must be"):
        PlantSpec("mujoco", noise=-1.0)
    with pytest.raises(InputError, match="delay must be an integer"):
        PlantSpec("mujoco", delay=0.5)  # type: ignore[arg-type]


def test_noise_is_seeded_gaussian_of_the_given_std() -> None:
    plant = ImperfectPlant(KinematicPlant(), noise=0.01, seed=3)
    plant.reset(np.zeros(4))
    samples = np.array([plant.read() for _ in range(4000)])
    assert samples.std() == pytest.approx(0.01, rel=0.05)
    assert abs(samples.mean()) < 1e-3
    np.testing.assert_array_equal(plant.true_q(), np.zeros(4))
    plant.reset(np.zeros(4))
    np.testing.assert_array_equal(plant.read(), samples[0])  # the same sequence again


def test_delay_applies_the_previous_command() -> None:
    plant = ImperfectPlant(KinematicPlant(), delay=1)
    plant.reset(np.zeros(2))
    plant.apply(np.array([1.0, 2.0]), 0.1)
    np.testing.assert_array_equal(plant.read(), [0.0, 0.0])  # zero until the first arrives
    plant.apply(np.array([5.0, 5.0]), 0.1)
    np.testing.assert_allclose(plant.read(), [0.1, 0.2])
    plant.reset(np.ones(2))  # reset empties the command pipe
    plant.apply(np.array([3.0, 3.0]), 0.1)
    np.testing.assert_array_equal(plant.read(), [1.0, 1.0])


def test_mujoco_plant_tracks_a_held_velocity_like_the_kinematic_model() -> None:
    robot = robots.mobile_lwr4()
    q0 = MOBILE_Q0
    mj, kin = MujocoPlant(robot), KinematicPlant()
    v = 0.2 * robot.v_max * np.sign(np.arange(10) % 3 - 1)
    for p in (mj, kin):
        p.reset(q0)
        for _ in range(10):
            p.apply(v, 0.1)
    # 1 s at constant velocity: the servo's lag (~8 ms) is all that remains.
    np.testing.assert_allclose(mj.read(), kin.read(), atol=0.01 * np.abs(v).max())
    np.testing.assert_allclose(mj.velocity(), v, atol=1e-3)


def test_each_plant_says_how_much_room_the_guard_keeps_for_its_tracking() -> None:
    robot = robots.lwr4()
    assert tracking_margin(None) == tracking_margin(KinematicPlant()) == 0.0
    physics = make_plant("mujoco", robot)
    assert tracking_margin(physics) == MujocoPlant.tracking_margin == 1e-3
    # Noise and delay wrap the plant, whose tracking it still is.
    assert tracking_margin(make_plant(PlantSpec("mujoco", noise=1e-4, delay=1), robot)) == 1e-3


class _SlackPlant(KinematicPlant):
    tracking_margin = 4e-3  # [m]


@pytest.mark.parametrize(
    ("plant", "given", "kept"),
    [("mujoco", None, 1e-3), (_SlackPlant(), None, 4e-3), ("mujoco", 0.0, 0.0), (None, 2e-3, 2e-3)],
)
def test_a_run_gives_the_controller_the_plants_tracking_margin_unless_told(
    plant: object, given: float | None, kept: float
) -> None:
    res = run_scenario(get_scenario("fixed-pose"), steps=2, plant=plant, tracking_margin=given)
    assert res.controller.tracking_margin == res.metrics["tracking_margin_m"] == kept


def test_fixed_pose_reaches_its_target_with_physics() -> None:
    sc = get_scenario("fixed-pose")
    res = run_scenario(sc, plant="mujoco")
    kin = run_scenario(sc, steps=30)
    m = res.metrics
    assert m["plant"] == "mujoco" and m["reached"] and m["solver_failures"] == 0
    assert m["position_error_m"]["final"] < sc.position_tol
    assert not np.allclose(res.log.q[:30], kin.log.q)  # it is a different plant
    # Physics lags the kinematic model but follows the same motion (within 0.15 rad).
    assert np.abs(res.log.q[:30] - kin.log.q).max() < 0.15


def test_cli_runs_with_the_mujoco_plant(tmp_path: Path) -> None:
    argv = ["run", "fixed-pose", "--plant", "mujoco", "--noise", "1e-4", "--delay", "--compensate"]
    assert main([*argv, "--steps", "5", "--out", str(tmp_path)]) == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["plant"] == "mujoco, noise 0.0001, delay 1" and m["steps"] == 5
    assert m["delay_compensation"] == 1
    assert m["tracking_margin_m"] == MujocoPlant.tracking_margin  # the plant's, planned for
    assert main([*argv, "--steps", "2", "--tracking-margin", "0.003", "--out", str(tmp_path)]) == 0
    assert json.loads((tmp_path / "metrics.json").read_text())["tracking_margin_m"] == 0.003


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--plant", "gazebo"], "invalid choice: 'gazebo'"),
        (["--noise", "-1"], "noise must be a finite number ≥ 0"),
        (["--delay", "-2"], "delay must be an integer ≥ 0"),
        (["--compensate"], "--compensate needs a command delay"),
        (["--tracking-margin", "-0.001"], "--tracking-margin must be a finite number in [0, 1] m"),
    ],
)
def test_cli_plant_errors(argv: list[str], message: str, capsys: pytest.CaptureFixture) -> None:
    code = None
    try:
        code = main(["run", "fixed-pose", *argv])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    assert message in capsys.readouterr().err


def test_missing_mujoco_names_the_extra(monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    with pytest.raises(BackendUnavailableError, match=r"pip install cnmpc\[sim\]"):
        make_plant("mujoco", robots.lwr4())
    assert main(["run", "fixed-pose", "--plant", "mujoco", "--steps", "1"]) == 2
    assert "cnmpc: error: the mujoco plant needs MuJoCo" in capsys.readouterr().err
