"""The shape registry: every shape's triangle count is its tessellation's, before allocating."""

import numpy as np
import pytest

import refshade
from refshade.shapes import SHAPES
from refshade.shapes.mesh import file_triangle_count

RANDOM_PARAMETERS = {
    "sphere": lambda g: {"radius": g.uniform(0.1, 3), "segments": int(g.integers(3, 80)),
                         "rings": int(g.integers(2, 40))},
    "cube": lambda g: {"size": g.uniform(0.1, 3), "subdivisions": int(g.integers(1, 12))},
    "die": lambda g: {"size": 2.0, "bevel": float(g.choice([0.0, g.uniform(0.01, 0.4)])),
                      "pip_radius": 0.1, "subdivisions": int(g.integers(1, 9))},
    "cylinder": lambda g: {"radius": g.uniform(0.1, 3), "height": g.uniform(0.1, 3),
                           "segments": int(g.integers(3, 200))},
    "mesh": lambda g: {"positions": g.normal(size=(10, 3)).tolist(),
                       "faces": g.integers(0, 10, size=(int(g.integers(1, 30)), 3)).tolist()},
}


def test_every_registered_shape_is_covered_here():
    assert set(RANDOM_PARAMETERS) == set(SHAPES)


@pytest.mark.parametrize("name", sorted(SHAPES))
@pytest.mark.parametrize("seed", range(8))
def test_triangle_count_equals_the_tessellation(name, seed):
    g = np.random.default_rng(seed)
    scene = refshade.scene_from_dict({"objects": [{"shape": name, **RANDOM_PARAMETERS[name](g)}]})
    obj = scene.objects[0]
    [mesh] = refshade.tessellate(scene)
    assert SHAPES[name].triangle_count(obj.params) == len(mesh.faces)


def test_the_die_counts_that_drifted_before():
    """The memory guard once estimated 7488 (default die) and 276 (sharp, n = 1)."""
    die = SHAPES["die"]
    assert die.triangle_count(die.defaults) == 6480
    assert die.triangle_count({**die.defaults, "bevel": 0.0, "subdivisions": 1}) == 318


@pytest.mark.parametrize("suffix", ["ply", "obj", "stl", "off", "glb"])
def test_mesh_files_are_counted_from_their_own_header(tmp_path, suffix):
    trimesh = pytest.importorskip("trimesh")
    sphere = trimesh.creation.icosphere(subdivisions=2)
    path = tmp_path / f"ball.{suffix}"
    sphere.export(path)
    assert file_triangle_count(path) == len(sphere.faces)
