import numpy as np
import pytest

import refshade

pytest_plugins = ["pytester"]


@pytest.fixture
def quad_scene(engine):
    """A factory for one-object scenes: an inline mesh, directional light, 64x64, rendered by
    each engine in turn (the ``engine`` fixture: every analytic test runs on both)."""

    def make(positions, faces, *, lights=None, material=None, shading=None, light_model=None,
             camera=None, size=(64, 64), extra=None, **obj):
        scene = {
            "image": {"width": size[0], "height": size[1]},
            "camera": camera or {"eye": [0, 0, 3], "fovy": 60.0},
            "lights": lights if lights is not None else [{"position": [0, 0, 1, 0]}],
            "objects": [{"shape": "mesh", "positions": positions, "faces": faces,
                         "material": material or {}, **obj}],
        }
        scene["shading"] = {"engine": engine, **(shading or {})}
        if light_model:
            scene["light_model"] = light_model
        scene.update(extra or {})
        return refshade.scene_from_dict(scene)

    return make


SQUARE = [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]]
SQUARE_FACES = [[0, 1, 2], [0, 2, 3]]


def rng(seed=0):
    return np.random.default_rng(seed)


refshade.engines.lifecycle.auto_start(False)      # a test's engine is its scene's or the fixture's


@pytest.fixture(params=["numpy", "numba"])
def engine(request):
    """Each engine in turn (like Mitsuba's variant fixtures): the test renders with
    ``engine=engine``; numba's runs skip where numba is not installed."""
    if request.param == "numba" and not refshade.engines.numba_installed():
        pytest.skip("numba is not installed")
    return request.param
