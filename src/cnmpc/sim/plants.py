"""Plants by name (like the solvers' registry), and the sensor/actuator imperfections of any plant.

``make_plant("mujoco", robot, noise=1e-4, delay=1)`` is the physics plant with Gaussian
measurement noise of 1e-4 rad (or m) and the command applied one sample late.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cnmpc._validate import nonneg
from cnmpc.errors import InputError
from cnmpc.robot import RobotModel
from cnmpc.servo import ServoSegment
from cnmpc.sim.plant import KinematicPlant, Plant

Factory = Callable[[RobotModel], Plant]


def _kinematic(robot: RobotModel) -> Plant:
    return KinematicPlant()


def _mujoco(robot: RobotModel) -> Plant:
    from cnmpc.sim.mujoco_plant import MujocoPlant

    return MujocoPlant(robot)


PLANTS: dict[str, Factory] = {"kinematic": _kinematic, "mujoco": _mujoco}


def available_plants() -> list[str]:
    """Names of the registered plants."""
    return sorted(PLANTS)


@dataclass(frozen=True)
class PlantSpec:
    """Which plant, and how imperfect its measurement and its command path are.

    Attributes:
        name: a registered plant (:func:`available_plants`).
        noise: standard deviation of the Gaussian noise on every measured joint [rad or m].
        delay: number of samples by which a command reaches the robot (0: at once).
        seed: seed of the noise generator.
    """

    name: str = "kinematic"
    noise: float = 0.0
    delay: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or self.name not in PLANTS:
            raise InputError(
                f"unknown plant {self.name!r}; available: {', '.join(available_plants())}"
            )
        nonneg("noise", self.noise)
        if isinstance(self.delay, bool) or not isinstance(self.delay, int) or self.delay < 0:
            raise InputError(f"delay must be an integer ≥ 0 (samples), got {self.delay!r}")

    @property
    def label(self) -> str:
        """A short description, e.g. ``mujoco, noise 0.001, delay 1``."""
        parts = [self.name]
        if self.noise:
            parts.append(f"noise {self.noise:g}")
        if self.delay:
            parts.append(f"delay {self.delay}")
        return ", ".join(parts)


class ImperfectPlant:
    """Another plant seen through a noisy sensor and a command path ``delay`` samples long.

    :meth:`read` adds seeded Gaussian noise of std ``noise`` [rad or m]; :meth:`apply` holds
    the command of ``delay`` samples ago and :meth:`apply_stream` follows the stream's segment
    of ``delay`` samples ago (at rest before the first ones arrive).
    """

    def __init__(self, plant: Plant, noise: float = 0.0, delay: int = 0, seed: int = 0) -> None:
        self.plant = plant
        self.noise = nonneg("noise", noise)
        self.delay = delay
        self._seed = seed
        self.reset_noise()
        self._queue: deque[np.ndarray] = deque()
        self._segments: deque[ServoSegment | None] = deque()

    def reset_noise(self) -> None:
        """Restart the noise sequence from the seed."""
        self._rng = np.random.default_rng(self._seed)

    def reset(self, q0: np.ndarray) -> None:
        self.plant.reset(q0)
        self.reset_noise()
        n = len(np.atleast_1d(q0))
        self._queue = deque(np.zeros(n) for _ in range(self.delay))
        self._segments = deque(None for _ in range(self.delay))  # None: at rest

    def read(self) -> np.ndarray:
        q = self.plant.read()
        return q + self._rng.normal(0.0, self.noise, q.shape) if self.noise else q

    @property
    def label(self) -> str:
        """The wrapped plant's label with the noise and delay, e.g. ``mujoco, delay 1``."""
        parts = [plant_label(self.plant)]
        if self.noise:
            parts.append(f"noise {self.noise:g}")
        if self.delay:
            parts.append(f"delay {self.delay}")
        return ", ".join(parts)

    @property
    def tracking_margin(self) -> float:
        """The wrapped plant's (:func:`tracking_margin`) [m]."""
        return tracking_margin(self.plant)

    def true_q(self) -> np.ndarray:
        """The joint positions without measurement noise [rad or m]."""
        return self.plant.read()

    def apply(self, v: np.ndarray, dt: float) -> None:
        self._queue.append(np.array(v, dtype=float))
        self.plant.apply(self._queue.popleft(), dt)

    def apply_stream(self, segment: ServoSegment) -> None:
        self._segments.append(segment)
        late = self._segments.popleft()
        self.plant.apply_stream(_at_rest(segment) if late is None else late)


def make_plant(spec: PlantSpec | str, robot: RobotModel) -> Plant:
    """The plant ``spec`` (or a plant name) for ``robot``."""
    spec = PlantSpec(spec) if isinstance(spec, str) else spec
    if not isinstance(spec, PlantSpec):
        raise InputError(f"plant must be a plant name or a PlantSpec, got {type(spec).__name__}")
    plant = PLANTS[spec.name](robot)
    if spec.noise or spec.delay:
        return ImperfectPlant(plant, spec.noise, spec.delay, spec.seed)
    return plant


def plant_label(plant: Plant | PlantSpec | str | None) -> str:
    """How a run's plant is named in ``metrics.json``: ``kinematic``, ``mujoco, delay 1``, …"""
    if plant is None:
        return "kinematic"
    if isinstance(plant, str):
        return PlantSpec(plant).label
    if isinstance(plant, PlantSpec):
        return plant.label
    if isinstance(plant, KinematicPlant):
        return "kinematic"
    return str(getattr(plant, "label", type(plant).__name__))


def tracking_margin(plant: Plant | None) -> float:
    """How much nearer than the servo stream ``plant`` may end up [m]: its
    ``tracking_margin`` attribute if it has one (the physics plant's), else 0 (the kinematic
    plant follows the stream exactly; ``None`` is the kinematic plant)."""
    return float(getattr(plant, "tracking_margin", 0.0))


def _at_rest(like: ServoSegment) -> ServoSegment:
    zero = np.zeros_like(like.v)
    return ServoSegment(like.t, zero, zero, zero)
