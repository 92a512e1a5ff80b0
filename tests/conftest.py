"""Fixtures shared across test folders."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import pytest

from cnmpc.ocp.transcription import Transcription, transcribe
from cnmpc.scenarios import get_scenario


class FirstStep(NamedTuple):
    """The NLP of a scenario's first control step, as the controller would pose it."""

    tr: Transcription
    p: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    w0: np.ndarray  # the cold-start guess: the robot held at q0


def _first_step(name: str, horizon: int | None = None) -> FirstStep:
    sc = get_scenario(name)
    pb = sc.problem if horizon is None else dataclasses.replace(sc.problem, horizon=horizon)
    tr = transcribe(pb)
    p = np.zeros(tr.params.size)
    refs = None if pb.is_path else [pb.task.reference(k * pb.Ts) for k in range(1, tr.N + 1)]
    obs = sc.obstacles(0.0) if sc.obstacles else None
    tr.pack_params(p, home=pb.robot.home, refs=refs, obstacles=obs)
    theta0 = pb.task.theta_min if pb.is_path else 0.0
    lbw, ubw = tr.bounds(sc.q0, theta0)
    return FirstStep(tr, p, lbw, ubw, tr.hold(sc.q0, theta0))


@pytest.fixture(scope="session")
def first_step() -> Callable[..., FirstStep]:
    """``first_step(name, horizon=None)``: the first-step NLP of built-in scenario ``name``."""
    return _first_step
