"""The error-against-run-time sweep, the Mach band measurement and the lecture's figures."""

import csv
import dataclasses

import numpy as np
import pytest

from refshade.tools import sweep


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


@pytest.mark.parametrize("elapsed, timed_runs", [(0.01, 3), (0.6, 2), (5.0, 1)])
def test_a_point_is_timed_repeats_times_or_until_a_second_is_spent(monkeypatch, elapsed, timed_runs):
    calls = []
    monkeypatch.setattr(sweep, "timed", lambda fn: (fn(), elapsed))
    result, seconds = sweep.timed_median(lambda: calls.append(1) or len(calls), repeats=3)
    assert len(calls) == 1 + timed_runs            # the warm-up call is not timed
    assert result == len(calls) and seconds == elapsed
