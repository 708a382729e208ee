"""Control-edge areas (chapter Eq. 2.30-2.36, 2.41) against hand formulas and constructions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from hydrobench.model.components import geometry as g


def test_sharp_spool_rectangular_and_triangular_against_hand_formulas() -> None:
    x = 0.3e-3
    assert g.sharp_spool_area(x, 8e-3) == pytest.approx(math.pi * 8e-3 * 0.3e-3, rel=1e-12)
    assert g.rectangular_groove_area(x, 2.0, 2e-3) == pytest.approx(2 * 2e-3 * 0.3e-3, rel=1e-12)
    # four 40 deg grooves: 4 * tan(40 deg) * (0.3 mm)^2 = 0.302 mm^2
    assert g.triangular_groove_area(x, 4.0, math.radians(40)) == pytest.approx(
        4 * 0.8390996 * 0.09e-6, rel=1e-6)
    for area in (g.sharp_spool_area(-1e-4, 8e-3), g.triangular_groove_area(0.0, 4, 0.7),
                 g.rectangular_groove_area(-1e-6, 2, 2e-3), g.circular_hole_area(0.0, 1, 2e-3)):
        assert area == 0.0


def _frustum_area(edge: np.ndarray, cone_point: np.ndarray, cone_dir: np.ndarray) -> float:
    """Lateral area of the frustum from a sharp edge (r, z) to the foot of its normal on
    the cone line through ``cone_point`` with direction ``cone_dir`` (meridian plane)."""
    u = cone_dir / np.linalg.norm(cone_dir)
    foot = cone_point + np.dot(edge - cone_point, u) * u
    slant = np.linalg.norm(edge - foot)
    return math.pi * (edge[0] + foot[0]) * slant


@pytest.mark.parametrize("alpha_deg", [15.0, 20.0, 45.0])
def test_conical_poppet_areas_against_the_frustum_construction(alpha_deg: float) -> None:
    d, x, a = 10e-3, 0.8e-3, math.radians(alpha_deg)
    # cone at the poppet: the cone (half-angle a to the axis) touches the edge (d/2, 0)
    # when closed; lifted by x its surface line passes through (d/2, x)
    cone = _frustum_area(np.array([d / 2, 0.0]), np.array([d / 2, x]),
                         np.array([math.sin(a), math.cos(a)]))
    assert g.poppet_cone_area(x, d, a) == pytest.approx(cone, rel=1e-12)
    # cone at the seat: the seat cone through (d/2, 0), the poppet's sharp edge at (d/2, x)
    seat = _frustum_area(np.array([d / 2, x]), np.array([d / 2, 0.0]),
                         np.array([math.sin(a), math.cos(a)]))
    assert g.seat_cone_area(x, d, a) == pytest.approx(seat, rel=1e-12)
    # both tend to pi d x sin(a) for small lifts (the chapter's approximation)
    small = 1e-6
    assert g.poppet_cone_area(small, d, a) == pytest.approx(math.pi * d * small * math.sin(a),
                                                            rel=1e-3)


def test_poppet_diff_area() -> None:
    d, x, a = 10e-3, 0.5e-3, math.radians(20)
    assert g.poppet_diff_area(x, d, a) == pytest.approx(math.pi * d * x * math.sin(a)
                                                        * math.cos(a), rel=1e-12)
    # the ring between the edge radius and the foot of the normal, to first order in x
    ring = math.pi * ((d / 2) ** 2 - (d / 2 - x * math.sin(a) * math.cos(a)) ** 2)
    assert g.poppet_diff_area(x, d, a) == pytest.approx(ring, rel=2e-2)


@pytest.mark.parametrize("ratio", [0.05, 0.25, 0.5, 0.8, 1.0])
def test_circular_hole_against_numerical_segment(ratio: float) -> None:
    d = 2e-3
    r = d / 2
    x = ratio * d
    # the textbook segment of height x: r^2 acos((r - x)/r) - (r - x) sqrt(2 r x - x^2)
    segment = r * r * math.acos((r - x) / r) - (r - x) * math.sqrt(2 * r * x - x * x)
    assert g.circular_hole_area(x, 3.0, d) == pytest.approx(3.0 * segment, rel=1e-12)
    # and the chord width 2 sqrt(r^2 - y^2) integrated from y = r - x to r
    numeric, _ = quad(lambda y: 2.0 * math.sqrt(max(r * r - y * y, 0.0)), r - x, r,
                      epsabs=0.0, epsrel=1e-12, limit=200)
    assert g.circular_hole_area(x, 3.0, d) == pytest.approx(3.0 * numeric, rel=1e-5)
    assert g.circular_hole_area(2 * d, 3.0, d) == pytest.approx(3 * math.pi * d * d / 4)


def test_circular_hole_approximation_error_as_documented() -> None:
    d = 1.0
    for ratio in np.linspace(0.01, 0.15, 15):
        exact = g.circular_hole_area(ratio, 1.0, d)
        assert abs(g.circular_hole_area_approx(ratio, 1.0, d) / exact - 1.0) <= 0.053
    assert g.circular_hole_area_approx(0.5, 1.0, d) / g.circular_hole_area(0.5, 1.0, d) \
        == pytest.approx(1.20, abs=0.01)


def test_edge_area_dispatch() -> None:
    x = 0.4e-3
    assert g.edge_area(g.SHARP_SPOOL, x, 6e-3, 0.0) == g.sharp_spool_area(x, 6e-3)
    assert g.edge_area(g.POPPET_CONE, x, 6e-3, 0.3) == g.poppet_cone_area(x, 6e-3, 0.3)
    assert g.edge_area(g.SEAT_CONE, x, 6e-3, 0.3) == g.seat_cone_area(x, 6e-3, 0.3)
    assert g.edge_area(g.TRIANGULAR, x, 2.0, 0.3) == g.triangular_groove_area(x, 2.0, 0.3)
    assert g.edge_area(g.RECTANGULAR, x, 2.0, 1e-3) == g.rectangular_groove_area(x, 2.0, 1e-3)
    assert g.edge_area(g.CIRCULAR, x, 2.0, 1e-3) == g.circular_hole_area(x, 2.0, 1e-3)
