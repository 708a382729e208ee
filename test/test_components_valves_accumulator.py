"""Bladder accumulator (chapter Eq. 2.120-2.124): gas laws, oil balance, empty bladder."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from hydrobench.circuits import accumulator
from hydrobench.config.components import shipped

BAR = 1e5


@pytest.fixture(scope="module")
def runs() -> dict[float, object]:
    values = shipped("accumulator")
    return {kappa: accumulator.charge_discharge(values, kappa) for kappa in (1.0, 1.4)}


@pytest.mark.parametrize("kappa", [1.0, 1.4])
def test_gas_follows_its_polytropic_law(runs: dict, kappa: float) -> None:
    values = shipped("accumulator")["accumulator"]
    r = runs[kappa]
    p_abs = r["p_gas"] + values["atmospheric_pressure"]
    invariant = p_abs * r["v_gas"] ** kappa
    reference = (values["precharge"] + values["atmospheric_pressure"]) * values["volume"] ** kappa
    assert np.all(np.abs(invariant / reference - 1.0) < 1e-12)
    assert r["v_oil"].max() > 0.4 * values["volume"]  # the charge went well into the range


@pytest.mark.parametrize("kappa", [1.0, 1.4])
def test_oil_balance_and_quasi_static_pressure_of_the_charge(runs: dict, kappa: float) -> None:
    values = shipped("accumulator")
    acc, rig = values["accumulator"], values["test_circuit"]
    r = runs[kappa]
    relief_opens = r.t[np.argmax(r["p_line"] >= 0.95 * rig["relief_cracking"])]
    charging = (r.t > 0.0) & (r.t < relief_opens)
    # every pumped litre is either compressed in the line (V_L/Be p, Eq. 2.23) or in the bladder
    pumped = rig["pump_flow"] * r.t[charging]
    stored = r["v_oil"][charging] + rig["line_volume"] / rig["bulk_modulus"] * r["p_line"][charging]
    assert np.all(np.abs(stored - pumped) <= 1e-6 * pumped.max())
    # at the last charging sample, the pressure that stores the pumped volume (port drop
    # neglected): p = (p0 + pa) (V / (V - V_oil))^kappa - pa with V_oil = pumped - V_L p / Be
    i = np.flatnonzero(charging)[-1]
    p0, pa, vmax = acc["precharge"], acc["atmospheric_pressure"], acc["volume"]

    def balance(p: float) -> float:
        v_oil = rig["pump_flow"] * r.t[i] - rig["line_volume"] / rig["bulk_modulus"] * p
        return (p0 + pa) * (vmax / (vmax - v_oil)) ** kappa - pa - p

    expected = brentq(balance, p0, rig["relief_cracking"])
    assert r["p_line"][i] == pytest.approx(expected, rel=2e-3)


def test_no_oil_below_the_precharge_and_an_empty_bladder_closes(runs: dict) -> None:
    values = shipped("accumulator")
    r = runs[1.4]
    p0 = values["accumulator"]["precharge"]
    below = r["p_line"] < p0 - 0.5 * BAR
    assert np.all(r["v_oil"][below & (r.t < values["test_circuit"]["charge_until"])] == 0.0)
    end = r.t > 0.95 * values["test_circuit"]["duration"]
    assert np.all(r["v_oil"] >= 0.0)
    assert np.all(r["v_oil"][end] == 0.0)            # discharged to the boundary V_gas = V_max
    assert np.all(r["p_line"][end] < 0.01 * BAR)     # the consumer then drains the line


def test_kappa_orders_the_stored_volume(runs: dict) -> None:
    # at the same final pressure an isothermal gas stores more oil than an adiabatic one:
    # V_oil = V (1 - ((p0 + pa)/(p + pa))^(1/kappa))
    values = shipped("accumulator")["accumulator"]
    p0, pa, v = values["precharge"], values["atmospheric_pressure"], values["volume"]
    for kappa, r in runs.items():
        i = int(np.argmax(r["v_oil"]))
        expected = v * (1 - ((p0 + pa) / (r["p_gas"][i] + pa)) ** (1 / kappa))
        assert r["v_oil"][i] == pytest.approx(expected, rel=1e-9)
    assert runs[1.0]["v_oil"].max() > runs[1.4]["v_oil"].max()
    assert math.isfinite(runs[1.4]["p_line"].max())
