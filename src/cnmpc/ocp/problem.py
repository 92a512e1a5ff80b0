"""The control problem, independent of how it is transcribed or solved."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from cnmpc import limits
from cnmpc._validate import in_range, int_in_range
from cnmpc.errors import InputError
from cnmpc.ocp.obstacles import ObstacleSettings
from cnmpc.ocp.weights import Weights
from cnmpc.robot import RobotModel, TestPoint
from cnmpc.scene import Scene
from cnmpc.tasks import Path, PoseTarget, Task, Trajectory


@dataclass(frozen=True, eq=False)
class Problem:
    """A Cartesian NMPC problem (paper eq. 12–17, 23–31, 34–37).

    Attributes:
        robot: the kinematic chain.
        task: a :class:`PoseTarget`, :class:`Trajectory` or :class:`Path`.
        Ts: sample time [s]; the model is ``q(k+1) = q(k) + Ts·v(k)`` (8).
        horizon: prediction steps Np.
        weights: cost weights.
        obstacles: how obstacles enter the problem.
        scene: static obstacle primitives (half-spaces, boxes, spheres); they enter the OCP as
            the obstacle points do (``obstacles.mode``).
        v_theta_min, v_theta_max: path speed bounds [θ units/s] (28); ``v_theta_min ≥ 0``
            allows forward motion only.
    """

    robot: RobotModel
    task: Task
    Ts: float = 0.1
    horizon: int = 10
    weights: Weights = field(default_factory=Weights)
    obstacles: ObstacleSettings = field(default_factory=ObstacleSettings)
    v_theta_min: float = 0.0
    v_theta_max: float = 0.5
    scene: Scene = field(default_factory=Scene)

    def __post_init__(self) -> None:
        if not isinstance(self.robot, RobotModel):
            raise InputError(f"robot must be a cnmpc.RobotModel, got {type(self.robot).__name__}")
        if not isinstance(self.task, PoseTarget | Trajectory | Path):
            raise InputError(
                f"task must be a PoseTarget, Trajectory or Path, got {type(self.task).__name__}"
            )
        self.robot.check_dynamic_limits()  # the OCP bounds every velocity change
        in_range("Ts", self.Ts, limits.SAMPLE_TIME)
        int_in_range("horizon", self.horizon, limits.HORIZON)
        if not isinstance(self.weights, Weights):
            raise InputError(f"weights must be a cnmpc.Weights, got {type(self.weights).__name__}")
        self.weights.check(self.robot.n_joints)
        if not isinstance(self.obstacles, ObstacleSettings):
            raise InputError(
                f"obstacles must be a cnmpc.ObstacleSettings, got {type(self.obstacles).__name__}"
            )
        in_range("v_theta_min", self.v_theta_min, limits.SPEED)
        in_range("v_theta_max", self.v_theta_max, limits.VELOCITY)
        if self.v_theta_min > self.v_theta_max:
            raise InputError(
                f"v_theta_min ({self.v_theta_min}) must be ≤ v_theta_max ({self.v_theta_max})"
            )
        if not isinstance(self.scene, Scene):
            raise InputError(f"scene must be a cnmpc.Scene, got {type(self.scene).__name__}")
        for tp in self.test_points:
            self.robot.link_index(tp.link)  # a test point on a link the robot lacks
        if (
            self.obstacles.mode.value != "none"
            and not self.test_points
            and self.robot.collision is None
        ):
            raise InputError(
                "obstacle mode needs test points or a collision model: the robot has neither "
                "and no test points were given"
            )

    @property
    def is_path(self) -> bool:
        """True for path following (θ is optimised)."""
        return isinstance(self.task, Path)

    @property
    def test_points(self) -> tuple[TestPoint, ...]:
        """The test points in use: the obstacle settings' or the robot's defaults."""
        tp = self.obstacles.test_points
        return self.robot.test_points if tp is None else tp


def with_room(problem: Problem, room: float) -> Problem:
    """``problem`` with every minimum distance larger by ``room`` [m]: each test point's d_min,
    the spheres' distance to the scene's primitives (``scene_d_min``) and the gap between the
    spheres of a pair (``self_margin``). ``problem`` itself when ``room`` is 0.

    A controller plans and guards with these for a robot that may end up to ``room`` nearer
    than its commands take it (``Controller(tracking_margin=…)``), so that the robot keeps
    the original ones.
    """
    if room == 0.0:
        return problem
    points = tuple(replace(tp, d_min=tp.d_min + room) for tp in problem.test_points)
    settings = problem.obstacles
    wider = replace(
        settings,
        test_points=points,
        scene_d_min=settings.scene_d_min + room,
        self_margin=settings.self_margin + room,
    )
    return replace(problem, obstacles=wider)
