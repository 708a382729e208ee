"""Component kernels against their equations, worked by hand or by finite differences here."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrobench.model.components import (
    counterbalance,
    damping,
    directional,
    flow_control_2way,
    relief_poppet,
    relief_spool,
    semi_empirical,
    solenoid,
    table_restriction,
)

RHO = 880.0
BAR = 1e5
LPM = 1e-3 / 60.0


def test_damping_orifice_force_and_velocity_are_inverse() -> None:
    area, k0 = math.pi * 0.008 ** 2 / 4, damping.orifice_coefficient(0.61, 0.8e-3, RHO)
    assert k0 == pytest.approx(0.61 * math.pi * 0.8e-3 ** 2 / 4 * math.sqrt(2 / RHO))
    for force in (-50.0, -2.0, 3.0, 80.0):           # outside the 1e3 Pa smoothing band
        v = damping.orifice_velocity(force, area, k0, 1e3)
        # Eq. 2.46: F_d - p_c A_d = rho A_d^3 v|v| / (2 Cd^2 A_0^2)
        rho_form = RHO * area ** 3 * v * abs(v) / (2 * 0.61 ** 2 * (math.pi * 0.8e-3 ** 2 / 4) ** 2)
        assert rho_form == pytest.approx(force, rel=1e-9)
        assert damping.orifice_force(v, area, k0, 0.0) == pytest.approx(force, rel=1e-9)


def test_damping_piston_coefficient_by_hand() -> None:
    # 12 mu l A^2 / (pi d h^3 (1 + 1.5 (e/h)^2)), d = 8 mm, h = 25 um, l = 5 mm, e = 10 um
    area = math.pi * 0.008 ** 2 / 4
    by_hand = 12 * 0.026 * 0.005 * area ** 2 / (math.pi * 0.008 * 25e-6 ** 3 * (1 + 1.5 * 0.16))
    assert damping.piston_coefficient(area, 0.008, 25e-6, 0.005, 10e-6, 0.026) == pytest.approx(
        by_hand, rel=1e-12)
    assert damping.piston_force(0.01, 500.0, 10 * BAR, area) == pytest.approx(
        10 * BAR * area + 5.0)


def test_stroke_boundary_rule() -> None:
    assert damping.bounded_velocity(-1.0, 0.0, 1e-3) == 0.0
    assert damping.bounded_velocity(1.0, 0.0, 1e-3) == 1.0          # may leave the seat
    assert damping.bounded_velocity(1.0, 1e-3, 1e-3) == 0.0
    assert damping.bounded_velocity(-1.0, 1e-3, 1e-3) == -1.0
    assert damping.bounded_velocity(-1.0, 5e-4, 1e-3) == -1.0        # free in between
    band = damping.STOP_BAND
    assert damping.bounded_velocity(-1.0, band / 2, 1e-3) == pytest.approx(-0.5)


def test_spool_relief_cracks_at_its_setting() -> None:
    d, kj = 0.008, 20e3
    x0 = relief_spool.preload_from_setting(100 * BAR, d, kj)
    p = relief_spool.pack(diameter=d, discharge_coefficient=0.61, jet_angle=math.radians(69),
                          spring=kj, preload=x0, damping_kind=damping.ORIFICE, damping_k=1e-8,
                          max_opening=2e-3, density=RHO)
    assert relief_spool.net_force(0.0, 100 * BAR, p) == pytest.approx(0.0, abs=1e-9)
    assert relief_spool.velocity(0.0, 99 * BAR, p) == 0.0           # shut below the setting
    assert relief_spool.velocity(0.0, 101 * BAR, p) > 0.0
    assert relief_spool.main_flow(0.0, 150 * BAR, p) == 0.0


@pytest.mark.parametrize("flange", [0.0, 0.5, 1.0])
def test_poppet_hydraulic_spring_is_the_opening_derivative(flange: float) -> None:
    p = relief_poppet.pack(seat=0.01, half_angle=math.radians(20), discharge_coefficient=0.61,
                           flange=flange, spring=1e5, preload=0.0, damping_kind=damping.PISTON,
                           damping_area=5e-5, damping_c=5e3, max_opening=3e-3, density=RHO)
    dp, h = 100 * BAR, 1e-9
    # Eq. 2.56 / 2.60: the hydraulic force falls by kh per metre of lift at small lift
    slope = (relief_poppet.net_force(2 * h, dp, p) - relief_poppet.net_force(h, dp, p)) / h
    assert -(slope + 1e5) == pytest.approx(relief_poppet.hydraulic_spring(dp, p), rel=1e-4)


def test_counterbalance_negative_hydraulic_spring_and_check_valve() -> None:
    a1 = counterbalance.load_area(0.008, 0.010)
    assert a1 == pytest.approx(math.pi * (1e-4 - 6.4e-5) / 4)
    p = counterbalance.pack(seat=0.008, poppet=0.010, half_angle=math.radians(15),
                            discharge_coefficient=0.61, pilot_area=4 * a1, spring=3e5,
                            preload=1.2e-3, damping_kind=damping.ORIFICE, damping_k=1e-8,
                            max_opening=1e-3, density=RHO, check_k=17.9 * LPM / math.sqrt(BAR))
    h = 1e-9
    p1, p2, p3 = 100 * BAR, 0.0, 10 * BAR
    slope = (counterbalance.net_force(2 * h, p1, p2, p3, p)
             - counterbalance.net_force(h, p1, p2, p3, p)) / h
    assert slope + 3e5 == pytest.approx(-counterbalance.hydraulic_spring(p1 - p2, p), rel=1e-4)
    # the check valve passes the reverse flow p2 -> p1 freely: 40 l/min at 5 bar
    assert counterbalance.flow(0.0, 0.0, 5 * BAR, p) == pytest.approx(-40 * LPM, rel=1e-3)
    assert counterbalance.flow(0.0, 100 * BAR, 0.0, p) == 0.0          # shut poppet


def test_two_way_series_orifices_and_intermediate_pressure() -> None:
    p = flow_control_2way.pack(diameter=0.006, discharge_coefficient=0.61,
                               jet_angle=math.radians(69), spring=2e3, preload=0.01,
                               damping_kind=damping.ORIFICE, damping_k=1e-8, max_opening=2e-3,
                               density=RHO)
    x, at, ps, p2 = 1e-4, 4e-6, 100 * BAR, 40 * BAR
    p1 = flow_control_2way.intermediate_pressure(x, at, ps, p2, p)
    q_comp = 0.61 * math.pi * 0.006 * x * math.sqrt(2 * (ps - p1) / RHO)
    q_throttle = 0.61 * at * math.sqrt(2 * (p1 - p2) / RHO)
    assert q_comp == pytest.approx(q_throttle, rel=1e-12)             # one flow through both
    assert flow_control_2way.flow(x, at, ps, p2, p) == pytest.approx(q_comp, rel=1e-12)
    assert flow_control_2way.flow(0.0, at, ps, p2, p) == 0.0


def _edges(lap: float) -> np.ndarray:
    row = directional.edge_row("sharp_spool", 0.006, 0.0, lap, 0.61)
    return directional.edge_table([row, row, row, row])


def test_directional_overlap_and_underlap() -> None:
    pp, pa, pb, pt = 100 * BAR, 40 * BAR, 30 * BAR, 0.0
    # positive overlap 0.2 mm: shut for |x| < 0.2 mm (Eq. 2.111)
    assert directional.flows(0.15e-3, pp, pa, pb, pt, _edges(0.2e-3), RHO, 1e4) == (0, 0, 0, 0)
    qa, qb, qp, qt = directional.flows(0.5e-3, pp, pa, pb, pt, _edges(0.2e-3), RHO, 1e4)
    k = 0.61 * math.pi * 0.006 * 0.3e-3 * math.sqrt(2 / RHO)
    assert qa == pytest.approx(k * math.sqrt(pp - pa))
    assert qb == pytest.approx(-k * math.sqrt(pb - pt))
    assert (qp, qt) == pytest.approx((qa, -qb))
    # underlap 0.1 mm at x = 0.05 mm: PA open by 0.15 mm, AT by 0.05 mm (Eq. 2.112)
    qa, *_ = directional.flows(0.05e-3, pp, pa, pb, pt, _edges(-0.1e-3), RHO, 1e4)
    k_pa = 0.61 * math.pi * 0.006 * 0.15e-3 * math.sqrt(2 / RHO)
    k_at = 0.61 * math.pi * 0.006 * 0.05e-3 * math.sqrt(2 / RHO)
    assert qa == pytest.approx(k_pa * math.sqrt(pp - pa) - k_at * math.sqrt(pa - pt))


def test_cv_valve_flows_follow_the_chapters_table() -> None:
    cv, pp, pa, pb, pt = 2.138e-8, 100 * BAR, 60 * BAR, 20 * BAR, 0.0
    qa, qb, qp, qt = semi_empirical.directional_flows(5.0, cv, pp, pa, pb, pt, 1e4)
    assert qa == pytest.approx(cv * 5 * math.sqrt(pp - pa))        # P -> A
    assert qb == pytest.approx(-cv * 5 * math.sqrt(pb - pt))       # B -> T (out of B)
    assert (qp, qt) == pytest.approx((qa, -qb))
    qa, qb, qp, qt = semi_empirical.directional_flows(-5.0, cv, pp, pa, pb, pt, 1e4)
    assert qa == pytest.approx(-cv * 5 * math.sqrt(pa - pt))       # A -> T
    assert qb == pytest.approx(cv * 5 * math.sqrt(pp - pb))        # P -> B
    assert (qp, qt) == pytest.approx((qb, -qa))
    assert semi_empirical.directional_flows(0.0, cv, pp, pa, pb, pt, 1e4) == (0, 0, 0, 0)
    assert semi_empirical.ct_flow(1.58e-7, 100 * BAR, 1e4) == pytest.approx(30 * LPM, rel=1e-3)


def test_solenoid_first_order_parameters_and_stops() -> None:
    gain, tau = solenoid.first_order_parameters(50.0, 10.0, 70.0, 25e3)
    assert gain == pytest.approx(50 / (10 * 25e3))
    assert tau == pytest.approx(70 / 25e3)
    assert solenoid.current_rate(0.0, 10.0, 10.0, 0.05) == pytest.approx(200.0)
    assert solenoid.acceleration(2.5e-3, 0.0, 100.0, 0.1, 70.0, 25e3, 2.5e-3) == 0.0
    assert solenoid.acceleration(2.5e-3, 0.0, 10.0, 0.1, 70.0, 25e3, 2.5e-3) < 0.0
    y = np.array([0.0, 3e-3, 0.1])
    solenoid.project_stops(y, 1, 2, 2.5e-3)
    assert (y[1], y[2]) == (2.5e-3, 0.0)


def test_table_restriction_interpolates_in_sqrt_dp() -> None:
    k = 1e-7
    dp = np.array([1.0, 4.0, 9.0]) * BAR
    q = k * np.sqrt(dp)                              # an orifice given by three points
    for drop in (0.3 * BAR, 2.5 * BAR, 7 * BAR, 20 * BAR):
        assert table_restriction.table_flow(drop, dp, q, 1e3) == pytest.approx(
            k * math.sqrt(drop), rel=1e-12)
        assert table_restriction.table_flow(-drop, dp, q, 1e3) == pytest.approx(
            -k * math.sqrt(drop), rel=1e-12)
    # Kv 1 m^3/h passes 1 m^3/h of water at 1 bar
    assert table_restriction.kv_to_k(1.0, 1000.0) * math.sqrt(BAR) == pytest.approx(1 / 3600)
    with pytest.raises(ValueError, match="increase"):
        table_restriction.check_table(np.array([2.0, 1.0]), np.array([1.0, 2.0]), "t")
