"""Collision spheres from plain data (a scenario file, JSON): ``{link, centre, radius}`` rows.

:func:`spheres_from_data` checks the rows and names the bad one. :func:`replace_spheres` makes
them the robot's whole collision model; :func:`add_spheres` adds them to its model (a tool,
a gripper). New pairs are chosen as for hand-made spheres (:mod:`.pairs`, by sampling).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np

from cnmpc._validate import as_array, nonneg
from cnmpc.collision.pairs import choose_pairs, sampled_model
from cnmpc.collision.parts import PartSpheres
from cnmpc.collision.sphere import CollisionModel, CollisionSphere
from cnmpc.errors import InputError, RobotModelError

if TYPE_CHECKING:  # the model builds on this package at run time
    from cnmpc.robot.model import RobotModel

KEYS = ("link", "centre", "radius")


def spheres_from_data(
    robot: RobotModel, rows: object, where: str = "spheres"
) -> tuple[CollisionSphere, ...]:
    """Spheres from a list of ``{"link": str, "centre": [x, y, z] (m), "radius": r (m)}``.

    Args:
        robot: the robot whose link frames the spheres name.
        rows: the list.
        where: how messages name the list, e.g. ``"[robot] spheres"``.

    Raises:
        InputError: a row is not a table with exactly those keys, a centre is not three finite
            numbers, or a radius is negative or not finite.
        RobotModelError: a link is not one of the robot's link frames.
    """
    if isinstance(rows, str | bytes | Mapping) or not isinstance(rows, Sequence):
        raise InputError(f"{where} must be a list of {{link, centre, radius}} tables, got {rows!r}")
    spheres = []
    for k, row in enumerate(rows):
        at = f"{where}[{k}]"
        if not isinstance(row, Mapping):
            raise InputError(f"{at} must be a table with keys {list(KEYS)}, got {row!r}")
        unknown = sorted(set(row) - set(KEYS))
        missing = [key for key in KEYS if key not in row]
        if unknown or missing:
            raise InputError(
                f"{at} must have exactly the keys {list(KEYS)}; "
                + (f"unknown {unknown}" if unknown else f"missing {missing}")
            )
        link = row["link"]
        if not isinstance(link, str) or link not in robot.link_names:
            raise RobotModelError(
                f"{at}.link: robot {robot.name!r} has no link {link!r}; links are "
                f"{list(robot.link_names)}"
            )
        centre = as_array(f"{at}.centre", row["centre"], (3,))
        radius = nonneg(f"{at}.radius", row["radius"])
        spheres.append(CollisionSphere(link, np.array(centre), radius))
    return tuple(spheres)


def replace_spheres(robot: RobotModel, spheres: Sequence[CollisionSphere]) -> CollisionModel:
    """A collision model of only ``spheres``; pairs sampled between their link frames."""
    return sampled_model(robot, PartSpheres.of_links(tuple(spheres)))


def add_spheres(robot: RobotModel, spheres: Sequence[CollisionSphere]) -> CollisionModel:
    """The robot's collision model (if any) with ``spheres`` added. Its own pairs are kept;
    each new sphere is paired with the spheres of the links that sampling pairs its link with
    (:func:`~cnmpc.collision.pairs.choose_pairs`, new and old spheres grouped by link)."""
    old = robot.collision if robot.collision is not None else CollisionModel(())
    new = tuple(spheres)
    # Parts: old spheres by link, new ones by link too but apart from the old ("+link").
    parts = tuple(s.link for s in old.spheres) + tuple(f"+{s.link}" for s in new)
    both = PartSpheres(old.spheres + new, parts)
    checked = choose_pairs(robot, both).checked
    n = len(old.spheres)
    added = tuple(
        (i, j)
        for i, j in itertools.combinations(range(len(parts)), 2)
        if j >= n and frozenset((parts[i], parts[j])) in checked
    )
    return CollisionModel(both.spheres, old.pairs + added)
