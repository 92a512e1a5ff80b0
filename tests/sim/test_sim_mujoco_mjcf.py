"""The MuJoCo model built from a RobotModel: kinematics, masses, limits and the servo."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from cnmpc import robots
from cnmpc.errors import InputError
from cnmpc.robot import RobotModel
from cnmpc.sim.mjcf import BodySettings, ServoSettings, build_model
from cnmpc.sim.mujoco_plant import MujocoPlant

URDF = Path(__file__).resolve().parents[2] / "src" / "cnmpc" / "data" / "lwr4.urdf"


def _robots() -> list[RobotModel]:
    # DH (placement = I, post = DH), mobile (prismatic joints), URDF (placement ≠ I, post = I).
    return [
        robots.lwr4(),
        robots.mobile_lwr4(),
        RobotModel.from_urdf(URDF, tip_link="link7").with_omni_base(name="mobile-urdf"),
    ]


def _random_q(robot: RobotModel, rng: np.random.Generator) -> np.ndarray:
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -2.0)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, 2.0)
    return rng.uniform(lo, hi)


@pytest.mark.parametrize("robot", _robots(), ids=lambda r: r.name)
def test_sites_match_every_frame_of_fk(robot: RobotModel) -> None:
    built = build_model(robot)
    model, data = built.model, mujoco.MjData(built.model)
    rng = np.random.default_rng(7)
    for _ in range(25):
        q = _random_q(robot, rng)
        data.qpos[built.qpos_adr] = q
        mujoco.mj_kinematics(model, data)
        frames = robot.frames(q)
        assert len(frames) == len(built.site_names)
        for T, name in zip(frames, built.site_names, strict=True):
            sid = model.site(name).id
            np.testing.assert_allclose(data.site_xpos[sid], T[:3, 3], atol=1e-9)
            np.testing.assert_allclose(data.site_xmat[sid].reshape(3, 3), T[:3, :3], atol=1e-9)
        tool = model.site(built.site_names[-1]).id
        np.testing.assert_allclose(data.site_xpos[tool], robot.fk(q)[:3, 3], atol=1e-9)


def test_masses_limits_and_gravity() -> None:
    arm, mobile = robots.lwr4(), robots.mobile_lwr4()
    m_arm = build_model(arm).model
    # 0.06 m capsules at 800 kg/m³: 15.7 kg (the LWR IV: ~16 kg); the platform adds 252 kg.
    assert m_arm.body_subtreemass[0] == pytest.approx(15.73, abs=0.01)
    m_mob = build_model(mobile).model
    assert m_mob.body_subtreemass[0] == pytest.approx(15.73 + 250 + 2, abs=0.01)
    np.testing.assert_allclose(m_arm.jnt_range, np.c_[arm.q_min, arm.q_max])
    assert m_arm.jnt_limited.all() and not m_mob.jnt_limited[:3].any()
    np.testing.assert_allclose(m_arm.opt.gravity, [0, 0, -9.81])
    assert m_arm.opt.timestep == 1e-3


def test_servo_step_response_has_the_bandwidth_of_a_real_velocity_loop() -> None:
    # The PI loop alone: the feed-forward would make a step's response one MuJoCo step long.
    robot = robots.lwr4()
    plant = MujocoPlant(robot, servo=ServoSettings(feedforward=False))
    q0 = np.deg2rad([0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0])
    for j in (1, 3, 6):  # shoulder and elbow under gravity, the wrist
        plant.reset(q0)
        v = np.zeros(7)
        v[j] = 0.05  # [rad/s], small enough not to saturate
        response = []
        for _ in range(150):
            plant.apply(v, 1e-3)
            response.append(plant.velocity()[j] / v[j])
        t63 = (np.argmax(np.array(response) > 1 - np.exp(-1)) + 1) * 1e-3
        f = 1 / (2 * np.pi * t63)
        assert 10 <= f <= 30, (j, f)  # first-order equivalent bandwidth [Hz]
        assert max(response) < 1.3  # a little overshoot from the integral
        assert response[-1] == pytest.approx(1.0, abs=0.01)
        assert plant.saturated_steps == 0


def test_servo_holds_still_under_gravity_and_saturates_at_the_effort_limit() -> None:
    robot = robots.lwr4()
    plant = MujocoPlant(robot)
    q0 = np.deg2rad([0.0, 60.0, 0.0, -30.0, 0.0, 60.0, 0.0])
    plant.reset(q0)
    plant.apply(np.zeros(7), 0.5)
    np.testing.assert_allclose(plant.read(), q0, atol=1e-9)
    # A full-speed step asks for more than the motors have: the effort is clamped.
    plant.apply(robot.v_max, 0.1)
    assert plant.saturated_steps > 0
    assert np.all(plant.peak_effort <= plant.built.effort * (1 + 1e-9))
    assert np.all(np.abs(plant.velocity()) <= robot.v_max * 1.3)


def test_apply_rejects_a_dt_that_is_not_whole_steps() -> None:
    plant = MujocoPlant(robots.lwr4())
    with pytest.raises(InputError, match="whole multiple"):
        plant.apply(np.zeros(7), 0.0105)
    with pytest.raises(InputError, match="v must have shape"):
        plant.apply(np.zeros(3), 0.01)


def test_settings_are_validated() -> None:
    with pytest.raises(InputError, match="density"):
        BodySettings(density=0.0)
    with pytest.raises(InputError, match="bandwidth_hz"):
        ServoSettings(bandwidth_hz=-1.0)
    with pytest.raises(InputError, match="7 entries"):
        build_model(robots.lwr4(), servo=ServoSettings(effort=(1.0, 2.0)))
    built = build_model(robots.lwr4(), servo=ServoSettings(effort=tuple(range(1, 8))))
    np.testing.assert_allclose(built.model.jnt_actfrcrange[:, 1], np.arange(1, 8))
