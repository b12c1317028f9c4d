# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The single-zone oracle (true model, state and disturbances): its QP, its bound, its options."""
from __future__ import annotations


import numpy as np
import pytest
from scipy.optimize import lsq_linear

from deepc_ros.cli import main
from deepc_ros.config import ConfigError, OsqpConfig, PlantConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim import building
from deepc_ros.sim.building import BuildingPlant
from deepc_ros.sim.loop import run_closed_loop
from deepc_ros.sim.oracle import ZoneOracle
from deepc_ros.studies.settings import StudyConfig
from deepc_ros.studies.study import report, run_study

TIGHT = OsqpConfig(eps_abs=1e-12, eps_rel=1e-12, max_iter=200_000)


def direct_first_input(x0, w_f, r, tf, u_min, u_max, size=1.0):
    """u_0 of min sum_j (y_{k+1+j} - r_j)^2 over u_min <= u <= u_max by bounded least squares.

    The prediction is built by simulating x_{j+1} = A x_j + B/size u_j + E w_j itself (free
    response, then one unit input at a time), not from the oracle's matrices.
    """
    def simulate(u):
        x, y = np.array(x0, float), []
        for j in range(tf):
            x = building.A @ x + building.B / size * u[j] + building.E @ w_f[j]
            y.append(building.C @ x)
        return np.array(y)

    free = simulate(np.zeros(tf))
    G = np.column_stack([simulate(np.eye(tf)[i]) - free for i in range(tf)])
    sol = lsq_linear(G, r - free, bounds=(u_min, u_max), method="bvls", tol=1e-14)
    return float(sol.x[0])


@pytest.mark.parametrize("scenario,k,size,interior", [
    ("with_gains", 79, 1.0, True), ("with_gains", 264, 2.0, True),
    ("without_gains", 227, 1.0, True), ("with_gains", 42, 1.0, False)])
def test_first_input_equals_the_direct_qp(scenario, k, size, interior):
    ctrl = ControllerConfig(osqp=TIGHT)
    plant = BuildingPlant(PlantConfig(scenario=scenario, size=size), k + 1, horizon=ctrl.tf)
    oracle = ZoneOracle(ctrl, size)
    for _ in range(k):  # the oracle's own closed loop up to step k
        plant.step(oracle.step_plant(plant).u)
    s = oracle.step_plant(plant)
    r = oracle.references(k)[1:]
    u0 = direct_first_input(plant.x, plant.w[k:k + ctrl.tf], r, ctrl.tf, ctrl.u_min, ctrl.u_max,
                            size)
    assert not s.fallback and s.phase == "control" and s.method == "oracle"
    assert abs(s.u - u0) <= 1e-5
    # the case is what it claims: an interior first input, or one at the methods' bound
    assert (ctrl.u_min + 1.0 < u0 < ctrl.u_max - 1.0) == interior


def test_oracle_bounds_every_method_on_a_noise_free_plant():
    cfg = StudyConfig(days=3, scenarios=("with_gains",), oracle=True,
                      plant=PlantConfig(noise_amplitude=0.0))
    result = run_study(cfg, progress=False)
    o = result["oracle"]["with_gains"]
    methods = result["scenarios"]["with_gains"]
    assert set(methods) == set(cfg.methods) and "oracle" not in methods
    for m, k in methods.items():
        assert o["rmse"] <= k["rmse"], m
        assert o["tdis_kh"] <= k["tdis_kh"], m
    text = report(result, {})
    assert "oracle (true model, lower bound)" in text and "--oracle" in text


def test_oracle_run_starts_where_the_methods_start():
    pc, cc = PlantConfig(), ControllerConfig(method="arx")
    tr_o, _ = run_closed_loop(pc, cc, 10, oracle=True)
    tr_a, _ = run_closed_loop(pc, cc, 10)
    n = cc.ident_steps
    assert np.array_equal(tr_o.u[:n], tr_a.u[:n])  # the same identification experiment
    assert tr_o.method[n:] == ["oracle"] * 10 and all(p == "control" for p in tr_o.phase[n:])


def test_bad_options_are_refused():
    with pytest.raises(ConfigError, match="'oracle' is not a data-driven method"):
        StudyConfig(methods=("arx", "oracle"))
    with pytest.raises(ConfigError, match="oracle="):
        StudyConfig(oracle="yes")
    with pytest.raises(ValueError, match="zone size"):
        ZoneOracle(ControllerConfig(), size=0.0)
    with pytest.raises(ValueError, match=r"expected \(3,\) and \(48, 3\)"):
        ZoneOracle(ControllerConfig()).step(0, np.zeros(3), np.zeros((48, 2)))
    with pytest.raises(ValueError, match="schedule"):
        run_closed_loop(PlantConfig(), ControllerConfig(), 1, oracle=True, schedule=lambda k: None)
    with pytest.raises(SystemExit):  # argparse: oracle is not in --methods
        main(["study", "--methods", "arx,oracle", "--quiet"])


def test_cli_oracle_flag(tmp_path):
    out = tmp_path / "s"
    assert main(["study", "--days", "1", "--methods", "arx", "--scenarios", "with_gains",
                 "--oracle", "--out", str(out), "--quiet"]) == 0
    import json
    kpi = json.loads((out / "kpi.json").read_text())
    assert set(kpi["oracle"]) == {"with_gains"} and kpi["config"]["oracle"] is True
    assert "oracle (true model, lower bound)" in (out / "report.md").read_text()
