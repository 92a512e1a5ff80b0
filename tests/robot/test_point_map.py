"""PointMap (mapped, on buffers) against the point function called at each configuration."""

from __future__ import annotations

import numpy as np
import pytest

from cnmpc.control.controller import _points_at
from cnmpc.ocp.collision_bodies import collision_bodies
from cnmpc.robot.point_map import PointMap
from cnmpc.scenarios import get_scenario
from cnmpc.solvers.codegen import CodegenOptions
from cnmpc.toolchain import compiler_works


@pytest.mark.parametrize(
    "name", ["fixed-pose-obstacles", "mobile-trajectory-constrained", "panda-self-collision"]
)
@pytest.mark.parametrize("m", [1, 4, 36])
def test_point_map_matches_one_call_per_configuration(name: str, m: int) -> None:
    pb = get_scenario(name).problem
    funs = [_points_at(pb, None)[0], collision_bodies(pb).centres_fun]
    rng = np.random.default_rng(m)
    for fun in funs:
        if fun.size2_out(0) == 0:
            continue
        pm = PointMap(fun)
        for _ in range(2):  # the second call reuses the buffers
            Q = rng.uniform(-2.0, 2.0, (m, pb.robot.n_joints))
            got = pm(Q)
            want = np.stack([np.asarray(fun(q)).T for q in Q])
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
        first = pm(Q)
        pm(Q + 1.0)
        np.testing.assert_allclose(first, want, rtol=0, atol=1e-12)  # a result is not reused


@pytest.mark.skipif(not compiler_works(), reason="needs a C compiler")
def test_the_compiled_test_points_give_the_interpreted_positions(tmp_path) -> None:
    """The generated C of the test points' positions (the controller's, with codegen on)
    gives the interpreted ones to 1e-12 m, at the guard's 38 configurations."""
    pb = get_scenario("mobile-trajectory-constrained").problem
    compiled, entry = _points_at(pb, CodegenOptions(cache_dir=tmp_path))
    assert compiled.class_name() == "External" and entry is not None
    Q = np.random.default_rng(3).uniform(-2.0, 2.0, (38, pb.robot.n_joints))
    got, want = PointMap(compiled)(Q), PointMap(_points_at(pb, None)[0])(Q)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
