"""`hydrobench identify-relief --step`: Cdyna recovered from a step response (Eq. 2.134)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hydrobench.circuits import semi_empirical_relief as ser
from hydrobench.circuits.base import input_table
from hydrobench.cli.main import main
from hydrobench.config.components import shipped
from hydrobench.model.components import semi_empirical as se


def test_cdyna_from_a_synthetic_step(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pref = 80e5
    c1, c2 = se.identify_static([(90e5, 10 / 60000), (105e5, 40 / 60000)], pref)
    values = ser.with_static(shipped("semi_empirical_relief"))
    true_cdyna = 1.7 * values["valve"]["cdyna"]
    values["valve"].update(reference_pressure=pref, c1=c1, c2=c2, cdyna=true_cdyna)
    inputs = input_table([(0.0, [10 / 60000]), (0.005, [10 / 60000]), (0.005, [30 / 60000]),
                          (1.0, [30 / 60000])])
    circuit = ser.build(values, inputs, bulk_modulus=1.4e9, volume=1e-3)
    result = circuit.offline(0.1, 401)
    rng = np.random.default_rng(3)
    p1_bar = result["p1"] / 1e5 + rng.normal(0, 0.05, len(result.t))
    csv = tmp_path / "step.csv"
    np.savetxt(csv, np.column_stack([result.t, p1_bar]), delimiter=",",
               header="time_s,p1_bar")
    code = main(["identify-relief", "--point", "90bar,10l/min", "--point", "105bar,40l/min",
                 "--pref", "80bar", "--step", str(csv), "--flow-before", "10l/min",
                 "--flow-after", "30l/min", "--step-time", "5ms", "--volume", "1l",
                 "--bulk-modulus", "1.4GPa", "--json"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["cdyna"] == pytest.approx(true_cdyna, rel=0.02)
    assert out["rms_pa"] < 0.1e5


def test_bad_step_file_is_one_clear_error(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    csv = tmp_path / "step.csv"
    csv.write_text("time_s,p1_bar\n0,1\n")
    code = main(["identify-relief", "--point", "90bar,10l/min", "--point", "105bar,40l/min",
                 "--pref", "80bar", "--step", str(csv), "--flow-after", "30l/min"])
    err = capsys.readouterr().err
    assert code == 2 and "step.csv" in err and "Traceback" not in err
