"""The collision slots chosen in C (ocp/slot_choice.py) are CollisionSlots.pack's and its
missed() decision is CollisionSlots.missed's: on random plans of the built-in robots, and on
clearances made to tie, with NaN among them."""

from __future__ import annotations

import casadi as cs
import numpy as np
import pytest

from cnmpc.control.collision_guard import compiled_sphere_clearances
from cnmpc.ocp import transcribe
from cnmpc.ocp.collision_bodies import SphereClearances
from cnmpc.ocp.collision_slots import nearest
from cnmpc.ocp.slot_choice import SlotChoice, library, slot_choice
from cnmpc.scenarios import get_scenario
from cnmpc.solvers.codegen import CodegenOptions, compile_library
from cnmpc.solvers.codegen_entry import codegen_entry

pytestmark = pytest.mark.skipif(library() is None, reason="needs a C compiler")

RNG = np.random.default_rng(11)


def _choice(name: str):
    tr = transcribe(get_scenario(name).problem)
    along, entry = compiled_sphere_clearances(tr, CodegenOptions())
    block = np.zeros(tr.collision.size)
    return tr, along, slot_choice(tr.collision, entry, tr.N + 1, block)


@pytest.mark.parametrize("name", ["panda-self-collision", "panda-table", "mobile-lwr4-platform"])
def test_the_choice_and_the_check_are_numpys_on_random_plans(name):
    """Sphere pairs (and a table's spheres per primitive) along random plans around home."""
    tr, along, choice = _choice(name)
    col, robot = tr.collision, tr.problem.robot
    assert choice is not None
    want = np.zeros(col.size)
    misses = 0
    for _ in range(60):
        Q = robot.home + 0.15 * RNG.normal(0.0, 1.0, (tr.N + 1, robot.n_joints)).cumsum(axis=0)
        choice.pack(Q)
        col.pack(want, along(Q))
        assert np.array_equal(choice.block, want)
        later = Q + RNG.normal(0.0, 0.3, Q.shape)
        missed = col.missed(want, along(later))
        assert choice.missed(later) is missed
        misses += missed
    assert 0 < misses < 60  # both answers were asked for


def _tied(tr, values: np.ndarray) -> SlotChoice:
    """A choice whose clearances are ``values`` at every configuration (compiled)."""
    q = cs.SX.sym("q", tr.problem.robot.n_joints)
    fun = cs.Function("tied_clearances", [q], [cs.DM(values) + 0 * q[0]])
    lib = compile_library("tied_clearances", [fun], CodegenOptions())
    block = np.zeros(tr.collision.size)
    return SlotChoice(tr.collision, codegen_entry(lib.path, fun.name()), 3, block, library())


@pytest.mark.parametrize("finite", [0.95, 0.03])
def test_ties_go_to_the_lower_index_and_nan_comes_last(finite):
    """Clearances rounded to 1 cm (many ties), some NaN; then nearly all NaN, so that some
    are chosen."""
    tr = transcribe(get_scenario("panda-table").problem)
    col = tr.collision
    b = col.bodies
    n_pairs, ms = len(b.pairs), len(b.scene_bodies)
    size = n_pairs + len(b.scene) * ms
    values = np.round(RNG.uniform(0.0, 0.05, size), 2)
    values[RNG.uniform(size=size) > finite] = np.nan
    choice = _tied(tr, values)
    Q = np.zeros((3, tr.problem.robot.n_joints))
    choice.pack(Q)
    flat = np.tile(values, (3, 1))
    scene = flat[:, n_pairs:].reshape(3, len(b.scene), ms)
    want = col.pack(np.zeros(col.size), SphereClearances(flat[:, :n_pairs], scene))
    assert np.array_equal(choice.block, want)
    chosen = nearest(n_pairs, col.n_self, flat[:, :n_pairs])
    order = sorted(range(n_pairs), key=lambda i: (np.isnan(values[i]), values[i], i))
    assert list(chosen) == sorted(order[: col.n_self])


def test_nothing_to_choose_gives_no_choice():
    tr = transcribe(get_scenario("fixed-pose-obstacles").problem)
    assert slot_choice(tr.collision, None, tr.N + 1, np.zeros(0)) is None
    pb = get_scenario("panda-self-collision").problem
    tr = transcribe(pb)
    assert slot_choice(tr.collision, None, tr.N + 1, np.zeros(tr.collision.size)) is None


def test_a_block_of_the_wrong_size_is_refused():
    tr, _, choice = _choice("panda-self-collision")
    with pytest.raises(ValueError, match="contiguous"):
        SlotChoice(tr.collision, choice._keep[0], tr.N + 1, np.zeros(3), library())
