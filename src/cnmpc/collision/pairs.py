"""Which sphere pairs are checked for self-collision.

Pairs are chosen between *parts* (:class:`~cnmpc.collision.parts.PartSpheres`). Never checked:
two parts on the same link frame (they do not move relative to each other) and parts on
adjacent link frames (parent and child in the chain; URDF links merged by fixed joints ride on
one frame, so this holds across them; the tool frame counts as the last link). Of the rest:

* with an SRDF, the pairs it disables (:mod:`.srdf`) are left out and all others are checked;
* without one, pairs are chosen as the MoveIt Setup Assistant does, by sampling ``samples``
  random configurations within the joint limits (seeded): a pair is left out if it is in
  collision at the home configuration (*default*), in at least ``always`` of the samples
  (*always*) or in none (*never*). MoveIt checks the meshes; we check the spheres, which cover
  them, so fewer pairs are *never* in collision and more are checked. A pair that never
  touched in the samples may still touch somewhere: more samples leave out fewer.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, NamedTuple

import casadi as cs
import numpy as np

from cnmpc._validate import positive_int
from cnmpc.collision.parts import PartSpheres
from cnmpc.collision.sphere import CollisionModel
from cnmpc.errors import InputError
from cnmpc.robot.frame_names import TOOL_LINK

if TYPE_CHECKING:  # the model builds on this package at run time
    from cnmpc.robot.model import RobotModel

#: Default number of sampled configurations and the "always in collision" fraction (MoveIt's).
SAMPLES = 10_000
ALWAYS = 0.95


class PairChoice(NamedTuple):
    """The part pairs checked for self-collision and why the others are not.

    Attributes:
        checked: part pairs (as two-element frozensets) whose spheres are checked.
        left_out: each left-out pair → ``"same link"``, ``"adjacent"``, ``"srdf"``,
            ``"default"``, ``"always"`` or ``"never"``.
    """

    checked: frozenset[frozenset[str]]
    left_out: dict[frozenset[str], str]


def choose_pairs(
    robot: RobotModel,
    spheres: PartSpheres,
    disabled: frozenset[frozenset[str]] | None = None,
    *,
    samples: int = SAMPLES,
    always: float = ALWAYS,
    seed: int = 0,
) -> PairChoice:
    """The part pairs to check (module doc); ``disabled``: the SRDF's pairs, or None to sample."""
    spheres.check()
    part_link = {p: s.link for s, p in zip(spheres.spheres, spheres.parts, strict=True)}
    left_out: dict[frozenset[str], str] = {}
    candidates = []
    for a, b in itertools.combinations(part_link, 2):
        pair = frozenset((a, b))
        ia, ib = (_chain_index(robot, part_link[p]) for p in (a, b))
        if ia == ib:
            left_out[pair] = "same link"
        elif abs(ia - ib) == 1:
            left_out[pair] = "adjacent"
        elif disabled is not None and pair in disabled:
            left_out[pair] = "srdf"
        else:
            candidates.append(pair)
    if disabled is None and candidates:
        left_out.update(_sampled_out(robot, spheres, candidates, samples, always, seed))
    checked = frozenset(p for p in candidates if p not in left_out)
    return PairChoice(checked, left_out)


def sampled_model(
    robot: RobotModel,
    spheres: PartSpheres,
    disabled: frozenset[frozenset[str]] | None = None,
) -> CollisionModel:
    """The collision model of ``spheres`` on ``robot``, pairs from :func:`choose_pairs`."""
    return collision_model(spheres, choose_pairs(robot, spheres, disabled).checked)


def collision_model(spheres: PartSpheres, checked: frozenset[frozenset[str]]) -> CollisionModel:
    """The :class:`CollisionModel` whose pairs are every sphere pair of the checked parts."""
    parts = spheres.check().parts
    pairs = tuple(
        (i, j)
        for i, j in itertools.combinations(range(len(parts)), 2)
        if frozenset((parts[i], parts[j])) in checked
    )
    return CollisionModel(spheres.spheres, pairs)


def _chain_index(robot: RobotModel, link: str) -> int:
    """Position of a link frame along the chain; the tool frame is the last link."""
    return robot.n_joints if link == TOOL_LINK else robot.link_index(link)


def _sampled_out(
    robot: RobotModel,
    spheres: PartSpheres,
    candidates: list[frozenset[str]],
    samples: int,
    always: float,
    seed: int,
) -> dict[frozenset[str], str]:
    """The candidate pairs that sampling leaves out, with the reason."""
    samples = positive_int("samples", samples)
    if isinstance(always, bool) or not isinstance(always, int | float) or not 0 < always <= 1:
        raise InputError(f"always must be a fraction in (0, 1], got {always!r}")
    lo, hi = _sampling_box(robot)
    Q = np.random.default_rng(seed).uniform(lo, hi, size=(samples, robot.n_joints))
    world = sphere_centres(robot, spheres, np.vstack([robot.home, Q]))  # (k, m, 3)
    r = np.array([s.radius for s in spheres.spheres])
    parts = np.array(spheres.parts)
    out: dict[frozenset[str], str] = {}
    for pair in candidates:
        a, b = sorted(pair)
        ia, ib = np.flatnonzero(parts == a), np.flatnonzero(parts == b)
        d = np.linalg.norm(world[:, ia, None, :] - world[:, None, ib, :], axis=3)
        hit = np.any(d < r[ia, None] + r[None, ib], axis=(1, 2))
        if hit[0]:
            out[pair] = "default"
        elif hit[1:].mean() >= always:
            out[pair] = "always"
        elif not hit[1:].any():
            out[pair] = "never"
    return out


def _sampling_box(robot: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """Joint ranges to sample; an unlimited joint over one turn (or ±1 m), the platform's
    x, y and yaw held at 0 (they move the whole robot)."""
    lo = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    hi = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    lo[: robot.n_platform] = hi[: robot.n_platform] = 0.0
    return lo, hi


def sphere_centres(robot: RobotModel, spheres: PartSpheres, Q: np.ndarray) -> np.ndarray:
    """World sphere centres at each configuration of ``Q`` (k, n): shape (k, m, 3) [m]."""
    q = cs.SX.sym("q", robot.n_joints)
    frames = robot.link_frames_sym(q)
    cols = []
    for s in spheres.spheres:
        T = frames[robot.link_index(s.link)]
        cols.append(T[:3, :3] @ cs.DM(s.centre) + T[:3, 3])
    f = cs.Function("centres", [q], [cs.horzcat(*cols)]).map(len(Q))
    out = np.array(f(np.asarray(Q, dtype=float).T))  # (3, m·k), column blocks per sample
    return out.reshape(3, len(Q), len(cols)).transpose(1, 2, 0)
