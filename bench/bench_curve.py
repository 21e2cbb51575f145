"""Curve kernel speed against scipy, OpenCascade, splipy and geomdl (issue 2's goals).

Cubic curve, 100 control points, 3D, 10^6 parameters; interpolation and
least squares against scipy's banded solvers; import time and first-call
latency in fresh processes.
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
from scipy.interpolate import BSpline, make_interp_spline, make_lsq_spline

import geometry
from bench.common import best_time, table, verdict
from service.occ.bridge import curve_to_occ

COUNT = 1_000_000


def evaluation() -> None:
    rng = np.random.default_rng(7)
    knots = geometry.open_uniform_knots(100, 3)
    points = rng.uniform(-1, 1, (100, 3))
    weights = rng.uniform(0.5, 2.0, 100)
    ours = geometry.BSplineCurve(3, knots, points)
    ours_rational = geometry.BSplineCurve(3, knots, points, weights)
    # non-uniform knots too, so the span search is not flattered by equal spacing
    uneven = np.concatenate(([0.0] * 4, np.sort(rng.random(96)) ** 2, [1.0] * 4))
    ours_uneven = geometry.BSplineCurve(3, uneven, points)
    scipy_curve = BSpline(knots, points, 3)
    scipy_uneven = BSpline(uneven, points, 3)
    t_random = rng.random(COUNT)
    t_sorted = np.linspace(0.0, 1.0, COUNT)
    ours.evaluate(t_random[:10])
    ours_rational.evaluate(t_random[:10])

    rows = []
    rates = {}
    for label, t in (("random t", t_random), ("sorted t", t_sorted)):
        scipy_time = best_time(lambda t=t: scipy_curve(t))
        ours_time = best_time(lambda t=t: ours.evaluate(t))
        rational_time = best_time(lambda t=t: ours_rational.evaluate(t))
        uneven_time = best_time(lambda t=t: ours_uneven.evaluate(t))
        scipy_uneven_time = best_time(lambda t=t: scipy_uneven(t))
        rates[label] = (COUNT / ours_time, COUNT / scipy_time, COUNT / rational_time)
        rows += [
            (label, "scipy BSpline (non-rational)", f"{COUNT / scipy_time / 1e6:.1f}", "1.00"),
            (label, "knotwork non-rational", f"{COUNT / ours_time / 1e6:.1f}", f"{scipy_time / ours_time:.2f}"),
            (label, "knotwork NURBS", f"{COUNT / rational_time / 1e6:.1f}", f"{scipy_time / rational_time:.2f}"),
            (label, "scipy, non-uniform knots", f"{COUNT / scipy_uneven_time / 1e6:.1f}", "1.00"),
            (
                label,
                "knotwork, non-uniform knots",
                f"{COUNT / uneven_time / 1e6:.1f}",
                f"{scipy_uneven_time / uneven_time:.2f}",
            ),
        ]

    # The slow peers on a sample of the parameters, rates extrapolated.
    sample = t_random[:20_000]
    occ = curve_to_occ(ours)
    occ_time = best_time(lambda: [occ.Value(float(x)) for x in sample], repeat=3)
    import splipy

    splipy_curve = splipy.Curve(splipy.BSplineBasis(4, knots), points)
    splipy_time = best_time(lambda: splipy_curve(sample), repeat=3)
    from geomdl import BSpline as GeomdlBSpline

    geomdl_curve = GeomdlBSpline.Curve()
    geomdl_curve.degree = 3
    geomdl_curve.ctrlpts = points.tolist()
    geomdl_curve.knotvector = knots.tolist()
    geomdl_sample = sample[:5_000].tolist()
    geomdl_time = best_time(lambda: geomdl_curve.evaluate_list(geomdl_sample), repeat=2)
    ours_rate = rates["random t"][0]
    for name, rate in (
        ("OpenCascade Geom_BSplineCurve.Value (Python loop)", sample.size / occ_time),
        ("splipy Curve(t)", sample.size / splipy_time),
        ("geomdl evaluate_list", len(geomdl_sample) / geomdl_time),
    ):
        rows.append(("random t", name, f"{rate / 1e6:.3f}", f"{ours_rate / rate:.1f}"))
    print("Evaluation: cubic, 100 control points, 3D, 1e6 parameters (M points/s; speed-up of knotwork)")
    table(rows, ("parameters", "implementation", "M pts/s", "knotwork / it"))
    ours_rate, scipy_rate, rational_rate = rates["random t"]
    print(f"goal evaluate >= 1.5x scipy: {verdict(ours_rate / scipy_rate, 1.5)}")
    print(f"goal rational evaluate >= scipy non-rational: {verdict(rational_rate / scipy_rate, 1.0)}")
    print(f"goal >= 20x OpenCascade from Python: {verdict(ours_rate / (sample.size / occ_time), 20)}")
    print(f"goal >= 200x geomdl: {verdict(ours_rate / (len(geomdl_sample) / geomdl_time), 200)}")


def fitting() -> None:
    rng = np.random.default_rng(3)
    x = np.sort(rng.random(100_000))
    big = np.column_stack((x, np.sin(10 * x), np.cos(7 * x)))
    u = geometry.parametrize(big, "chord")
    geometry.interpolate(big[:100], 3)
    ours_time = best_time(lambda: geometry.interpolate(big, 3, "chord"))
    scipy_solve = best_time(lambda: make_interp_spline(u, big, k=3))
    scipy_total = best_time(lambda: make_interp_spline(geometry.parametrize(big, "chord"), big, k=3))
    small = big[::200][:500]
    u_small = geometry.parametrize(small)
    ours_small = best_time(lambda: geometry.interpolate(small, 5), repeat=20)
    scipy_small = best_time(lambda: make_interp_spline(u_small, small, k=5), repeat=20)
    rows = [
        (
            "interpolate 1e5 points, p=3",
            f"{ours_time * 1e3:.1f}",
            f"{scipy_solve * 1e3:.1f}",
            f"{scipy_total * 1e3:.1f}",
            f"{ours_time / scipy_solve:.2f}",
        ),
        (
            "interpolate 500 points, p=5",
            f"{ours_small * 1e3:.2f}",
            f"{scipy_small * 1e3:.2f}",
            "",
            f"{ours_small / scipy_small:.2f}",
        ),
    ]
    from OCP.GeomAPI import GeomAPI_Interpolate
    from OCP.gp import gp_Pnt
    from OCP.TColgp import TColgp_HArray1OfPnt

    def occ_interpolate(data: np.ndarray) -> None:
        array = TColgp_HArray1OfPnt(1, len(data))
        for i, p in enumerate(data, 1):
            array.SetValue(i, gp_Pnt(*map(float, p)))
        solver = GeomAPI_Interpolate(array, False, 1e-9)
        solver.Perform()

    occ_small = best_time(lambda: occ_interpolate(small), repeat=5)
    occ_10k = best_time(lambda: occ_interpolate(big[::10][:10_000]), repeat=3)
    ours_10k = best_time(lambda: geometry.interpolate(big[::10][:10_000], 3), repeat=5)
    rows.append(
        (
            "interpolate 500 points, OCC GeomAPI_Interpolate (cubic)",
            f"{geometry_small_cubic(small) * 1e3:.2f}",
            f"{occ_small * 1e3:.2f} (OCC)",
            "",
            "",
        )
    )
    rows.append(
        (
            "interpolate 1e4 points p=3 vs OCC",
            f"{ours_10k * 1e3:.2f}",
            f"{occ_10k * 1e3:.2f} (OCC)",
            "",
            f"{ours_10k / occ_10k:.3f}",
        )
    )
    from geomdl import fitting as geomdl_fitting

    start = time.perf_counter()
    geomdl_fitting.interpolate_curve(small.tolist(), 5)
    geomdl_once = time.perf_counter() - start
    rows.append(
        (
            "interpolate 500 points p=5 vs geomdl",
            f"{ours_small * 1e3:.2f}",
            f"{geomdl_once * 1e3:.0f} (geomdl)",
            "",
            f"{ours_small / geomdl_once:.5f}",
        )
    )

    fit = geometry.approximate(big, 3, 1000)
    ours_lsq = best_time(lambda: geometry.approximate(big, 3, 1000))
    scipy_lsq = best_time(lambda: make_lsq_spline(fit.parameters, big, fit.curve.knots, 3), repeat=3)
    scipy_lsq_normal = best_time(
        lambda: make_lsq_spline(fit.parameters, big, fit.curve.knots, 3, method="norm-eq"), repeat=3
    )
    rows.append(
        (
            "approximate 1e5 points -> 1000 control points",
            f"{ours_lsq * 1e3:.1f}",
            f"{scipy_lsq * 1e3:.1f} (qr) / {scipy_lsq_normal * 1e3:.1f} (norm-eq)",
            "",
            f"{ours_lsq / scipy_lsq:.2f} / {ours_lsq / scipy_lsq_normal:.2f}",
        )
    )
    print(
        "\nFitting (ms; 'ours / peer' below 1 means faster). knotwork includes its chord parameters;"
        " 'scipy solve' is given them precomputed"
    )
    table(rows, ("case", "knotwork ms", "peer ms (scipy solve)", "scipy incl. parameters", "ours / peer"))
    print(
        f"goal interpolate 1e5 within 1.5x scipy: {'met' if ours_time <= 1.5 * scipy_solve else 'MISSED'}"
        f" ({ours_time / scipy_solve:.2f}x of scipy's solve alone, {ours_time / scipy_total:.2f}x with its parameters)"
    )
    print(
        f"goal interpolate 500 points p=5 under 5 ms: {'met' if ours_small < 5e-3 else 'MISSED'}"
        f" ({ours_small * 1e3:.2f} ms)"
    )
    print(
        f"goal approximate within 1.5x make_lsq_spline: {'met' if ours_lsq <= 1.5 * scipy_lsq else 'MISSED'}"
        f" ({ours_lsq / scipy_lsq:.2f}x of its default, {ours_lsq / scipy_lsq_normal:.2f}x of norm-eq)"
    )


def geometry_small_cubic(points: np.ndarray) -> float:
    return best_time(lambda: geometry.interpolate(points, 3), repeat=20)


def startup() -> None:
    code_import = "import time; t = time.perf_counter(); import geometry; print(time.perf_counter() - t)"
    code_first = (
        "import time, numpy as np, geometry; t = time.perf_counter();"
        "c = geometry.BSplineCurve(3, geometry.open_uniform_knots(100, 3), np.random.rand(100, 3));"
        "c.evaluate(np.random.rand(100_000)); c.derivatives(0.5, 2);"
        "geometry.interpolate(np.random.rand(50, 3), 3); geometry.approximate(np.random.rand(200, 3), 3, 20);"
        "geometry.circle((0, 0, 0), 1.0).evaluate(np.linspace(0, 1, 30_000));"
        "print(time.perf_counter() - t)"
    )
    imports = [float(subprocess.check_output([sys.executable, "-c", code_import], text=True)) for _ in range(3)]
    firsts = [float(subprocess.check_output([sys.executable, "-c", code_first], text=True)) for _ in range(3)]
    print("\nStart-up in fresh processes (numba kernels loaded from the cache filled by `make install`)")
    print(f"import geometry: best {min(imports):.2f} s (goal < 2 s: {'met' if min(imports) < 2 else 'MISSED'})")
    print(
        f"first calls (evaluate, derivatives, interpolate, approximate, circle): best {min(firsts) * 1e3:.0f} ms"
        f" (a compile would take > 1 s: {'no compile pause' if min(firsts) < 0.5 else 'PAUSE'})"
    )


def main() -> None:
    evaluation()
    fitting()
    startup()


if __name__ == "__main__":
    main()
