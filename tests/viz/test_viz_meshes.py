"""The robot's URDF visuals as viewer meshes: units against Pinocchio's mesh loader, the
triangle budget, primitives, and the capsule fallback for a mesh that does not load."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from cnmpc import robots
from cnmpc.robot.visual import Visual
from cnmpc.scenarios import get_scenario
from cnmpc.viz.meshes import MAX_FACES, triangles, visual_meshes
from cnmpc.viz.scene import Capsule, Mesh, build_scene

pytest.importorskip("trimesh", reason="needs the viz extra")


def test_panda_meshes_are_in_metres_and_within_the_triangle_budget() -> None:
    import coal

    robot = robots.panda()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # every Panda mesh loads
        meshes, failed = visual_meshes(robot)
    assert failed == () and len(meshes) == len(robot.visuals) == 11
    assert all(len(m.faces) <= MAX_FACES for m in meshes)
    # Pinocchio's loader (assimp, via coal) reads the same file to the same box [m]: the DAE's
    # unit and up axis are applied alike, and the decimation keeps the shape.
    link2 = robot.visuals[2]
    bvh = coal.MeshLoader().load(str(link2.path))
    bvh.computeLocalAABB()
    v = meshes[2].vertices
    np.testing.assert_allclose(v.min(axis=0), bvh.aabb_local.min_, atol=3e-3)
    np.testing.assert_allclose(v.max(axis=0), bvh.aabb_local.max_, atol=3e-3)
    sc = get_scenario("panda-pose-obstacles")
    scene = build_scene(sc.problem, sc.name, sc.q0)
    assert all(isinstance(b, Mesh) for b in scene.bodies)  # no capsules left


def test_primitives_have_their_sizes() -> None:
    eye = np.eye(4)
    box = triangles(Visual("base", "box", eye, size=(0.2, 0.3, 0.1)))[0]
    np.testing.assert_allclose(np.ptp(box, axis=0), [0.2, 0.3, 0.1], atol=1e-12)
    cyl = triangles(Visual("base", "cylinder", eye, size=(0.04, 0.2)))[0]
    np.testing.assert_allclose(np.ptp(cyl, axis=0), [0.08, 0.08, 0.2], atol=1e-3)
    ball = triangles(Visual("base", "sphere", eye, size=(0.03,)))[0]
    np.testing.assert_allclose(np.linalg.norm(ball, axis=1), 0.03, atol=1e-9)


def test_a_mesh_that_fails_to_load_falls_back_to_capsules(tmp_path: Path) -> None:
    bad = tmp_path / "broken.stl"
    bad.write_text("not a mesh")
    panda = robots.panda()
    visuals = tuple(
        dataclasses.replace(v, path=bad) if v.link == "panda_link3" else v for v in panda.visuals
    )
    robot = dataclasses.replace(panda, visuals=visuals)
    with pytest.warns(UserWarning, match="panda_link3") as record:
        meshes, failed = visual_meshes(robot)
    assert len(record) == 1 and failed == ("panda_link3",)
    assert len(meshes) == 10
    sc = get_scenario("panda-pose-obstacles")
    problem = dataclasses.replace(sc.problem, robot=robot)
    with pytest.warns(UserWarning):
        scene = build_scene(problem, sc.name, sc.q0)
    caps = [b for b in scene.bodies if isinstance(b, Capsule)]
    assert caps and {c.link for c in caps} == {robot.link_index("panda_link3")}
