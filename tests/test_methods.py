# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The method table (control/methods.py): one registration makes a method known everywhere.

A fifth, dummy method (IV DeePC's predictor with its input gain scaled) is registered in one place,
the ``dummy`` fixture, and then accepted by the config, run by the closed loop and reported by the
study; the fixture unregisters it so the other tests see the built-in table only.
"""
from __future__ import annotations

import copy
import json
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from deepc_ros.cli import main as cli_main
from deepc_ros.config import ConfigError, OsqpConfig, PlantConfig
from deepc_ros.control import methods
from deepc_ros.control.controller import build_qp
from deepc_ros.control.predictor import LinearPredictor
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.loop import run_closed_loop
from deepc_ros.studies import presentation
from deepc_ros.studies.settings import StudyConfig
from deepc_ros.studies.study import run_study

ROOT = Path(__file__).resolve().parents[1]
GAIN_SCALE = 1.1  # the dummy's input gain relative to IV's
SHORT = {"ident_steps": 300}  # the shortest identification the Hankel depth allows is 221 samples


def dummy_predictor(model) -> LinearPredictor:
    """IV DeePC's predictor with G scaled: a different, still sensible method."""
    iv = model.predictor("iv")
    return LinearPredictor("dummy", iv.F, GAIN_SCALE * iv.G, meta={"based_on": "iv"})


@pytest.fixture
def dummy():
    """The dummy method, registered for one test and removed afterwards."""
    entry = methods.register(methods.Method("dummy", methods.DEEPC,
                                            predictor=dummy_predictor,
                                            equation="eq. iv2b, G scaled"))
    presentation.LABELS["dummy"] = "Dummy DeePC"  # how the studies show it
    try:
        yield entry
    finally:
        methods.unregister("dummy")
        del presentation.LABELS["dummy"]
    assert "dummy" not in methods.names()


def test_builtin_table_is_the_papers_four_then_the_family():
    assert methods.BUILTIN == ("arx", "op", "bl", "iv")
    assert methods.names() == methods.BUILTIN + methods.FAMILY
    assert methods.get("arx").kind == methods.MODEL and methods.get("arx").lifted is None
    assert methods.deepc_names(methods.BUILTIN) == ("op", "bl", "iv")
    assert all(methods.get(m).lifted is not None for m in methods.deepc_names(methods.BUILTIN))


def test_unknown_name_is_a_config_error_naming_it_and_the_registered_ones(dummy):
    for make in (lambda: methods.get("nosuch"), lambda: ControllerConfig(method="nosuch"),
                 lambda: StudyConfig(methods=("arx", "nosuch"))):
        with pytest.raises(ConfigError) as exc:
            make()
        text = str(exc.value)
        assert "'nosuch'" in text
        for name in methods.names():  # the dummy included: the list is the live table
            assert name in text


def test_registration_refuses_a_taken_name_and_a_bad_one():
    with pytest.raises(ConfigError, match="already registered"):
        methods.register(methods.Method("iv", methods.DEEPC, predictor=dummy_predictor,
                                        equation="-"))
    with pytest.raises(ConfigError, match="lower-case identifier"):
        methods.Method("Bad Name", methods.DEEPC, predictor=dummy_predictor, equation="-")
    with pytest.raises(ConfigError, match="kind"):
        methods.Method("odd", "neural", predictor=dummy_predictor, equation="-")
    assert methods.names() == methods.BUILTIN + methods.FAMILY


def test_a_string_builder_names_an_importable_callable():
    assert methods.resolve("deepc_ros.control.builders:build_iv").__name__ == "build_iv"
    with pytest.raises(ConfigError, match="cannot be imported"):
        methods.resolve("deepc_ros.control.model:no_such_builder")
    with pytest.raises(ConfigError, match="module:attribute"):
        methods.resolve("no colon here")


def test_dummy_is_accepted_by_the_config_and_rejected_after_unregistering(dummy):
    assert ControllerConfig(method="dummy").method == "dummy"
    assert StudyConfig(methods=("arx", "dummy")).methods == ("arx", "dummy")
    methods.unregister("dummy")
    try:
        with pytest.raises(ConfigError, match="'dummy'"):
            ControllerConfig(method="dummy")
    finally:
        methods.register(dummy)  # for the fixture's own unregister


def test_dummy_runs_in_the_closed_loop(dummy):
    plant, cfg = PlantConfig(), ControllerConfig(method="dummy", **SHORT)
    steps = 24
    traj, ctrl = run_closed_loop(plant, cfg, steps)
    control = traj.control_mask()
    assert int(control.sum()) == steps
    assert set(np.asarray(traj.method)[control]) == {"dummy"}
    assert not traj.fallback[control].any()
    assert np.all((traj.u[control] >= cfg.u_min - 1e-9) & (traj.u[control] <= cfg.u_max + 1e-9))
    # The QP it ran is the dummy's predictor, i.e. IV's with the input gain scaled.
    pred = ctrl.qp("dummy").predictor
    iv = ctrl.model.predictor("iv")
    assert pred.name == "dummy"
    assert np.allclose(pred.G, GAIN_SCALE * iv.G) and np.allclose(pred.F, iv.F)
    # A method without a lifted form runs its condensed
    # form under formulation "lifted" (as ARX does).
    lifted = build_qp(ctrl.model, "dummy", formulation="lifted")
    assert lifted.predictor.name == "dummy"


def test_dummy_without_a_constant_column_variant_refuses_affine(dummy):
    _, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(method="dummy", **SHORT), 1)
    model = copy.copy(ctrl.model)  # a shallow copy whose cfg asks for the constant column
    with pytest.raises(ConfigError, match="method='dummy' with affine=true"):
        replace(ctrl.model.cfg, affine=True)  # refused when the config is built
    model.cfg = replace(ctrl.model.cfg, method="iv", affine=True)
    with pytest.raises(ConfigError, match="'dummy' has no constant-column variant"):
        build_qp(model, "dummy")


def test_dummy_is_reported_by_the_study(dummy, tmp_path):
    cfg = StudyConfig(days=0.5, methods=("arx", "dummy"), scenarios=("with_gains",),
                      settle_hours=1.0,
                      controller=ControllerConfig(**SHORT))
    result = run_study(cfg, tmp_path, progress=False)
    kpi = json.loads((tmp_path / "kpi.json").read_text())
    row = kpi["scenarios"]["with_gains"]["dummy"]
    assert row["rmse"] == pytest.approx(result["scenarios"]["with_gains"]["dummy"]["rmse"])
    assert np.isfinite(row["rmse"]) and row["fallbacks"] == 0
    report = (tmp_path / "report.md").read_text()
    assert "| Dummy DeePC |" in report and "| ARX-MPC |" in report
    # A DeePC-kind method counts as DeePC in the paper's findings (ARX against the DeePC variants).
    evidence = [f["evidence"] for f in kpi["findings"]
                if f["finding"] == "ARX-MPC has the smallest tracking RMSE"]
    assert evidence and f"{row['rmse']:.4f}" in evidence[0]


def test_config_osqp_reaches_the_lifted_qps_and_fixed_fields_are_refused():
    _, ctrl = run_closed_loop(PlantConfig(), ControllerConfig(**SHORT), 1)
    model = copy.copy(ctrl.model)
    # The default config: each lifted form solves with its own tuned settings.
    lifted = [m for m in methods.deepc_names() if methods.get(m).lifted is not None]
    for m in lifted:
        qp = build_qp(model, m, formulation="lifted")
        for key, value in methods.get(m).lifted.osqp.items():
            assert getattr(qp.settings, key) == value, (m, key)
    # A setting changed in the config reaches every QP the methods build, lifted ones included.
    osqp = OsqpConfig(max_iter=12345, eps_rel=2e-6)
    cfg = replace(model.cfg, formulation="lifted", osqp=osqp)
    model.cfg = cfg
    for m in lifted:
        qp = build_qp(model, m)
        assert qp.settings.max_iter == 12345 and qp.settings.eps_rel == 2e-6, m
    # What the lifted BL fixes cannot be set: rejected when the config is built, with the reason.
    with pytest.raises(ConfigError, match=r"osqp\.sigma=0\.0001 .*lifted 'bl'.*sigma is 1e-3"):
        ControllerConfig(formulation="lifted", osqp=OsqpConfig(sigma=1e-4))
    assert ControllerConfig(formulation="condensed", osqp=OsqpConfig(sigma=1e-4)).osqp.sigma == 1e-4


def test_methods_subcommand(capsys, dummy):
    assert cli_main(["methods"]) == 0
    assert capsys.readouterr().out.split() == list(methods.names())
    assert cli_main(["methods", "--schedule"]) == 0
    assert capsys.readouterr().out.strip() == ",".join(methods.default_schedule())
    assert cli_main(["methods", "--check", "dummy"]) == 0
    assert cli_main(["methods", "--check", "nosuch"]) == 2
    err = capsys.readouterr().err
    assert "'nosuch'" in err and f"{', '.join(methods.BUILTIN + methods.FAMILY)}, dummy" in err


def test_run_demo_refuses_an_unknown_method_before_starting_nodes(tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "run_demo.sh"), "--method", "nosuch",
                           "--out", str(out)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "--method nosuch" in proc.stderr and "unknown method 'nosuch'" in proc.stderr
    assert "arx, op, bl, iv" in proc.stderr
    assert not out.exists()  # nothing started, nothing written
