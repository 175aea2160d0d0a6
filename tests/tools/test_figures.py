"""The error-against-run-time sweep, the Mach band measurement and the lecture's figures."""


import numpy as np

import refshade
from refshade.tools import figures


def test_lecture_sheets_have_their_panels():
    sheets = figures.sheets()
    assert {k: len(v) for k, v in sheets.items()} == {
        "lecture-terms": 4, "lecture-shading": 3, "lecture-highlights": 2, "lecture-die": 2}
    # the equation is a sum of its terms: inside the sphere (where the ambient-only image
    # has its constant colour) and where the sum is not clamped, the full image is the sum
    # (one sample per pixel: a mean of clamped samples is not the clamp of a mean)
    ambient, diffuse, specular, everything = (refshade.render(s, method="phong", supersample=1)
                                              for s in figures.term_scenes().values())
    total = ambient + diffuse + specular
    inside = np.all(np.isclose(ambient, ambient[110, 110], rtol=0, atol=1e-12), axis=2)
    inside &= np.all(total < 1.0, axis=2)
    assert inside.sum() > 20000
    np.testing.assert_allclose(everything[inside], total[inside], atol=1e-12)
    assert specular.max() > 0.6
    n100, n800 = (im for _, im in sheets["lecture-highlights"])
    assert (n800.max(axis=2) > 0.9).sum() < (n100.max(axis=2) > 0.9).sum()   # sharper highlight
