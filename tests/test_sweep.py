"""The error-against-run-time sweep, the Mach band measurement and the lecture's figures."""

import csv
import dataclasses

import numpy as np
import pytest

import refshade
from refshade.tools import figures, machbands, sweep


def test_pareto_front_keeps_only_undominated_points():
    points = [(1.0, 0.5), (2.0, 0.6), (3.0, 0.1), (0.5, 0.9), (4.0, 0.1)]
    assert sweep.pareto_front(points) == [(0.5, 0.9), (1.0, 0.5), (3.0, 0.1)]


def test_image_error_of_a_known_shift():
    a = np.zeros((4, 4, 3))
    b = a + 0.01
    b[0, 0] = 0.5
    rmse, max_abs, share = sweep.image_error(b, a)
    assert rmse == pytest.approx(np.sqrt((45 * 0.01**2 + 3 * 0.25) / 48))
    assert max_abs == 0.5 and share == 1.0       # 0.01 > 1/255 everywhere


def test_sweep_rows_csv_and_plot(tmp_path):
    pytest.importorskip("matplotlib")
    case = sweep.Case("sphere", sweep.sphere_scene(20.0, "blinn", 48, 36),
                      lambda k: {"segments": 8 * k, "rings": 4 * k})
    rows = sweep.run_sweep([case], levels=(1, 2, 8), supersamples=(1, 2), reference_supersample=4,
                           repeats=1, progress=False)
    assert len(rows) == 3 * 3 * 2 + 2
    for method in ("flat", "gouraud", "phong"):
        errors = [r.rmse for r in rows if r.method == method and r.supersample == 2]
        assert errors == sorted(errors, reverse=True), (method, errors)   # finer is closer
    exact = [r for r in rows if r.method == "exact"]
    assert [r.level for r in exact] == [0, 0] and all(r.seconds > 0 for r in rows)
    path = sweep.write_csv(rows, tmp_path / "sweep.csv")
    lines = path.read_text().splitlines()
    assert lines[0].startswith("# date: ") and any(l.startswith("# cpu: ") for l in lines)
    table = list(csv.DictReader(l for l in lines if not l.startswith("#")))
    assert len(table) == len(rows) and float(table[0]["rmse"]) == pytest.approx(rows[0].rmse,
                                                                                rel=1e-5)
    assert sweep.read_csv(path)[5] == dataclasses.replace(rows[5], **{
        k: float(f"{getattr(rows[5], k):.6g}") for k in ("seconds", "rmse", "max_abs",
                                                         "share_over_1_255")})
    assert sweep.plot(rows, tmp_path / "sweep.png").stat().st_size > 10_000


def test_mach_bands_are_measured_as_the_lecture_says():
    """Units: levels of 255 (jump), levels per pixel (kink); 1200 pixels across the sphere.

    A continuous profile's "jump" is only its second difference, |f''| < 0.01 level here;
    0.25 level leaves room for rounding. The exact profile's kink is its curvature over
    one pixel, below 0.05 level per pixel away from the terminator."""
    stats = {s.method: s for s in machbands.measure()[0]}
    assert stats["flat"].largest_jump > 10.0                       # constant shading jumps
    for method in ("gouraud", "phong", "exact"):
        assert stats[method].largest_jump < 0.25                   # the others are continuous
    assert stats["gouraud"].largest_kink > 10 * stats["exact"].largest_kink   # its slope breaks
    assert stats["phong"].largest_kink < stats["gouraud"].largest_kink / 2    # far less
    assert stats["exact"].largest_kink < 0.05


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
