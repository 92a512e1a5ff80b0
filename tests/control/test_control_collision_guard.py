"""The clearance guard on sphere pairs and primitives (control/collision_guard.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cnmpc.control import Controller
from cnmpc.control.clearance_guard import guard_velocity
from cnmpc.control.collision_guard import checked_columns, collision_clearances, sphere_clearances
from cnmpc.ocp import transcribe
from cnmpc.ocp.obstacles import Obstacles
from cnmpc.scene import signed_distance
from cnmpc.solvers.codegen import CODEGEN_ENV, CodegenOptions, compiler_works


def _reference(pb, q: np.ndarray, centres) -> np.ndarray:
    """Every pair's and every sphere–primitive clearance [m] from the numeric frames."""
    model = pb.robot.collision
    C, r = centres(pb.robot, np.asarray(q, dtype=float)), model.radii()
    pairs = np.array(model.pairs)
    d = np.linalg.norm(C[pairs[:, 0]] - C[pairs[:, 1]], axis=-1)
    own = d - r[pairs[:, 0]] - r[pairs[:, 1]] - pb.obstacles.self_margin
    moving = np.array([s.link != "base" for s in model.spheres])  # the base cannot move away
    scene = [
        (signed_distance(p, C) - r - pb.obstacles.scene_d_min)[moving] for p in pb.scene.primitives
    ]
    return np.concatenate([own, *scene])


def test_guard_keeps_clear_pairs_clear_and_depth_from_growing(
    collision_problem, sphere_centres
) -> None:
    pb = collision_problem(mode="constraint")
    tr = transcribe(pb)
    extra = collision_clearances(tr)
    np.testing.assert_allclose(
        extra(np.array([[0.1, 0.2, 0.3]]))[0], _reference(pb, [0.1, 0.2, 0.3], sphere_centres)
    )
    rng = np.random.default_rng(11)
    scaled = 0
    for _ in range(200):
        q = rng.uniform(-2.5, 2.5, 3)
        v = rng.uniform(-15.0, 15.0, 3)
        v_out, alpha, _ = guard_velocity(
            lambda Q: np.zeros((len(Q), 0, 3)),
            np.zeros(0),
            Obstacles.coerce(None),
            q,
            v,
            pb.Ts,
            extra=extra,
        )
        now = _reference(pb, q, sphere_centres)
        after = _reference(pb, q + pb.Ts * v_out, sphere_centres)
        clear = now >= 0
        assert np.all(after[clear] >= -1e-6)
        assert np.maximum(-after[~clear], 0).sum() <= -now[~clear].sum() + 1e-6
        scaled += alpha < 1.0
    assert scaled > 10  # the check is not vacuous


def _needs_compiler() -> None:
    if not compiler_works():
        pytest.skip("no working C compiler: the clearances stay interpreted")


def test_compiled_sphere_clearances_equal_the_interpreted_ones(
    collision_problem, tmp_path: Path
) -> None:
    """The generated C of ``clearances_fun`` gives the interpreted values (to 1e-12 m) at 1, 2
    and 11 configurations, through the slots' map and through the guard's clearances."""
    _needs_compiler()
    tr = transcribe(collision_problem(mode="constraint", self_slots=2))
    bodies = tr.collision.bodies
    compiled = sphere_clearances(tr, CodegenOptions(cache_dir=tmp_path))
    assert compiled.fun.class_name() == "External"
    assert sphere_clearances(tr, None).fun is bodies.clearances_fun
    guard, reference = collision_clearances(tr, compiled), collision_clearances(tr)
    rng = np.random.default_rng(5)
    for h in (1, 2, 11):
        Q = rng.uniform(-2.5, 2.5, (h, 3))
        got, want = compiled(Q), bodies.clearances_along(Q)
        np.testing.assert_allclose(got.own, want.own, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.scene, want.scene, rtol=0, atol=1e-12)
        np.testing.assert_allclose(guard(Q), reference(Q), rtol=0, atol=1e-12)


@pytest.mark.parametrize(("mode", "self_slots"), [("constraint", 2), ("none", 2), ("cost", 1)])
def test_the_checked_columns_are_the_guards_clearances(
    collision_problem, mode: str, self_slots: int
) -> None:
    """The guard's clearances are those columns of every sphere pair's and sphere's (what its
    check in C gathers from the generated function), in the same order."""
    pb = collision_problem(mode=mode, self_slots=self_slots)
    tr = transcribe(pb)
    columns, guard = checked_columns(tr), collision_clearances(tr)
    if guard is None:
        assert columns is None
        return
    Q = np.random.default_rng(6).uniform(-2.5, 2.5, (7, 3))
    every = np.array([np.asarray(tr.collision.bodies.clearances_fun(q)).ravel() for q in Q])
    np.testing.assert_array_equal(every[:, columns], guard(Q))


def _commands(pb, steps: int = 6) -> np.ndarray:
    """The velocities of a few closed-loop steps of the interpreted rti on ``pb``."""
    ctl = Controller(pb, solver="rti", solver_options={"codegen": False})
    q, out = np.array([0.3, 2.2, -2.0]), []  # folded: pairs near, the guard and slots busy
    for k in range(steps):
        cmd = ctl.step(q, k * pb.Ts)
        out.append(cmd.v)
        q = cmd.q_next
    return np.array(out)


#: Builds of the package's own C sources, made once per machine whatever $CNMPC_CODEGEN says.
_HANDWRITTEN = (
    "ocpqp-", "kernels-", "point_distances-", "screen_kernel-", "guard_first-", "usual_step-",
    "reference_rows-", "slot_choice-", "point_choice-", "sqp_loop-",
)  # fmt: skip


def _generated(cache: Path) -> list[Path]:
    """Libraries of generated code in ``cache`` (not the package's own C: the riccati QP
    solver, the kernels)."""
    return [d for d in cache.iterdir() if not d.name.startswith(_HANDWRITTEN)]


def test_the_controller_compiles_its_sphere_clearances_when_codegen_is_on(
    collision_problem, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``$CNMPC_CODEGEN=0``: interpreted, nothing compiled; on (with a compiler): a library
    of the clearances, used by the slots and the guard alike, one of the test points'
    positions, and the same commands."""
    pb = collision_problem(mode="constraint", self_slots=2)
    monkeypatch.setenv("CNMPC_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv(CODEGEN_ENV, "0")
    ctl = Controller(pb, solver="rti", solver_options={"codegen": False})
    assert ctl._spheres.fun is ctl.transcription.collision.bodies.clearances_fun
    assert not _generated(tmp_path)
    interpreted = _commands(pb)
    _needs_compiler()
    monkeypatch.setenv(CODEGEN_ENV, "1")
    ctl = Controller(pb, solver="rti", solver_options={"codegen": False})
    assert ctl._spheres.fun.class_name() == "External"
    assert ctl._positions.fun.class_name() == "External"
    built = sorted(d.name.split("-")[0] for d in _generated(tmp_path))
    assert built == ["sphere_clearances", "test_points"]
    np.testing.assert_allclose(_commands(pb), interpreted, rtol=0, atol=1e-12)


def test_without_a_compiler_the_controller_keeps_the_interpreted_clearances(
    collision_problem, no_compiler: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(CODEGEN_ENV, "1")
    ctl = Controller(collision_problem(mode="constraint"), "rti", {"codegen": False})
    assert ctl._spheres.fun is ctl.transcription.collision.bodies.clearances_fun
    assert ctl._guard.first is None  # the guard decides in Python
