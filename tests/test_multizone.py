# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Controllers of the coupled building (deepc_ros/control/multizone.py) and its closed loop.

* the multi-output ARX fit recovers a known MIMO ARX system and its predictor is its simulation;
* on noise-free data every architecture's IV predictor is exact without coupling; with coupling
  the centralized one stays exact, the decentralized one errs by kelvins over the horizon and
  the distributed one (given the neighbours' true temperatures) by the inter-sample part only;
* the decentralized architecture is the package's per-zone controller, bit for bit;
* the oracle's one-step prediction is the building's next temperature;
* the plan exchange: rounds, messages, the Jacobi stop, the cooperative agents' sensitivity; a
  zone's inbox takes only good plans of its neighbours, keeps the last good one, shifts a late
  one, and a foreign plan does not change its commands;
* without coupling, a zone's decentralized loop does not depend on the other zones;
* bad architecture settings: clear errors.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from deepc_ros.config import ConfigError, PlantConfig
from deepc_ros.control.arx import arx_predictor, fit_arx_mimo
from deepc_ros.control.controller import ClosedLoopController
from deepc_ros.control.identification import IdentificationData
from deepc_ros.control.multizone import (ArchitectureConfig, CoupledController, NeighbourPlans,
                                         agents_of, excitations, hankel_rows, sensitivity)
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.coupled import CoupledBuilding, CoupledConfig
from deepc_ros.sim.coupled_loop import coupled_kpis, identify, run_controller

NOISE_FREE = PlantConfig(noise_amplitude=0.0, scenario="without_gains")


def test_mimo_arx_fit_recovers_a_known_system_and_predicts_it():
    rng = np.random.default_rng(5)
    na, nb, nu, nw, ny, T = 2, 2, 2, 1, 2, 400
    a = np.stack([0.5 * np.eye(ny) + 0.05 * rng.standard_normal((ny, ny)),
                  -0.2 * np.eye(ny) + 0.05 * rng.standard_normal((ny, ny))])
    b = rng.standard_normal((nb, ny, nu))
    c = rng.standard_normal((nb, ny, nw))
    u, w = rng.standard_normal((T, nu)), rng.standard_normal((T, nw))
    y = np.zeros((T + 1, ny))
    for t in range(1, T):  # y_{t+1} = sum A_i y_{t+1-i} + sum B_i u_{t-i} + C_i w_{t-i}
        y[t + 1] = (a[0] @ y[t] + a[1] @ y[t - 1] + b[0] @ u[t] + b[1] @ u[t - 1]
                    + c[0] @ w[t] + c[1] @ w[t - 1])
    m = fit_arx_mimo(u, w, y, na, nb)
    assert np.max(np.abs(m.a - a)) < 1e-9 and np.max(np.abs(m.b - b)) < 1e-9
    assert np.max(np.abs(m.c - c)) < 1e-9
    tini, tf = 3, 5
    pred = arx_predictor(m, tini, tf)
    k = 300  # p = [u_ini; w_ini; y_ini; w_f], time-major, y_ini = y_{k-tini+1..k}
    p = np.concatenate([u[k - tini:k].ravel(), w[k - tini:k].ravel(),
                        y[k - tini + 1:k + 1].ravel(), w[k:k + tf].ravel()])
    yhat = pred.predict(p, u[k:k + tf].ravel())
    assert np.max(np.abs(yhat - y[k + 1:k + tf + 1].ravel())) < 1e-9


def _open_loop_prediction_errors(kappa: float) -> dict[str, float]:
    """Largest error of each architecture's IV prediction over Tf on fresh noise-free data.

    The distributed agents are given the neighbours' true temperatures as their forecast.
    """
    cfg = CoupledConfig(zones=3, kappa=kappa, plant=NOISE_FREE)
    ctrl = ControllerConfig(ident_steps=720)
    T, tf, t, n = ctrl.ident_steps, ctrl.tf, ctrl.tini, 200
    b = CoupledBuilding(cfg, T + n, horizon=tf)
    U = np.vstack([excitations(ctrl, 3), excitations(replace(ctrl, excitation_seed=50), 3)[:n]])
    Y, W = [], []
    for k in range(T + n):
        o = b.observe()
        Y.append(o.y_measured)
        W.append(o.w_measured)
        b.step(U[k])
    Y.append(b.observe().y_measured)
    Y, W = np.array(Y), np.array(W)
    out = {}
    for arch in ("decentralized", "distributed", "centralized"):
        ctl = CoupledController("iv", ArchitectureConfig(arch), cfg.neighbours, ctrl, U[:T],
                                W[:T], Y[:T + 1])
        err = 0.0
        for k in range(T + t, T + n - tf, 10):
            yhat = np.zeros((tf, 3))
            for a in ctl.agents:
                z, c, nm = list(a.spec.zones), list(a.spec.coupled), a.model.norm
                wi = np.hstack([W[k - t:k], Y[k - t:k][:, c]]) if c else W[k - t:k]
                wf = np.hstack([W[k:k + tf], Y[k:k + tf][:, c]]) if c else W[k:k + tf]
                p = np.concatenate([np.ravel(nm.u(U[k - t:k][:, z])), np.ravel(nm.w(wi)),
                                    np.ravel(nm.y(Y[k - t + 1:k + 1][:, z])), np.ravel(nm.w(wf))])
                y = a.base.predict(p, np.ravel(nm.u(U[k:k + tf][:, z])))
                yhat[:, z] = nm.y_phys(y.reshape(tf, len(z)))
            err = max(err, float(np.max(np.abs(yhat - Y[k + 1:k + tf + 1]))))
        out[arch] = err
    return out


def test_every_architecture_predicts_exactly_without_coupling():
    errs = _open_loop_prediction_errors(0.0)
    assert max(errs.values()) < 1e-8, errs


def test_with_coupling_only_the_centralized_predictor_is_exact_and_distributed_is_close():
    errs = _open_loop_prediction_errors(1.0)
    assert errs["centralized"] < 1e-8, errs
    # ignoring the neighbours costs kelvins over 8 h; knowing their temperatures at the steps
    # leaves only what happens between samples (the neighbours' heaters within a step)
    assert errs["decentralized"] > 0.5, errs
    assert errs["distributed"] < 0.05 * errs["decentralized"], errs


def test_decentralized_is_the_per_zone_controller_bit_for_bit():
    cfg = CoupledConfig(zones=3, kappa=0.3)
    ctrl = ControllerConfig(ident_steps=400, method="iv")
    steps = 30
    exp = identify(cfg, ctrl, steps)
    tr = run_controller(exp, "iv", ArchitectureConfig("decentralized"), ctrl, steps)
    T, t = ctrl.ident_steps, ctrl.tini
    for i in range(3):
        c = ClosedLoopController(replace(ctrl, reference=cfg.reference(i)),
                                 ident=IdentificationData(exp.u[:, i].copy(), exp.w.copy(),
                                                          exp.y[:, i].copy()))
        c.preload_history(exp.u[-t:, i], exp.w[-t:], exp.y[T - t:T, i])
        u = [c.step(T + s, tr.y_measured[s, i], exp.building.w[T + s:T + s + ctrl.tf, :2])
             for s in range(steps)]
        assert np.array_equal(np.array(u), tr.u[:, i])


def test_oracle_predicts_the_next_temperature_exactly():
    cfg = CoupledConfig(zones=3, kappa=1.0)
    ctrl = ControllerConfig(ident_steps=300)
    exp = identify(cfg, ctrl, 20)
    tr = run_controller(exp, "oracle", ArchitectureConfig(), ctrl, 20)
    assert np.max(np.abs(tr.y_next[:-1] - tr.y_true[1:])) < 1e-9
    assert np.all(tr.u >= ctrl.u_min) and np.all(tr.u <= ctrl.u_max)


@pytest.fixture(scope="module")
def chain3():
    cfg = CoupledConfig(zones=3, kappa=1.0)
    ctrl = ControllerConfig(ident_steps=720)
    return cfg, ctrl, identify(cfg, ctrl, 36)


def test_plan_exchange_counts_rounds_and_messages(chain3):
    cfg, ctrl, exp = chain3
    degree = sum(len(nb) for nb in cfg.neighbours)  # plans sent per round: 1 + 2 + 1
    one = run_controller(exp, "arx", ArchitectureConfig("distributed"), ctrl, 36)
    assert np.all(one.rounds == 1) and np.all(one.messages == degree)
    jac = run_controller(exp, "arx", ArchitectureConfig("distributed", 10, 1e-3), ctrl, 36)
    assert np.all(jac.rounds >= 1) and np.all(jac.rounds <= 10) and np.any(jac.rounds > 1)
    assert np.array_equal(jac.messages, jac.rounds * degree)
    # the rounds stop once the plans settle: a tolerance no change reaches stops after one
    loose = run_controller(exp, "arx", ArchitectureConfig("distributed", 10, 1e6), ctrl, 36)
    assert np.array_equal(loose.u, one.u) and np.all(loose.rounds == 1)
    for arch in ("decentralized", "centralized"):
        tr = run_controller(exp, "arx", ArchitectureConfig(arch), ctrl, 36)
        assert np.all(tr.messages == 0) and np.all(tr.rounds == 1)
    assert coupled_kpis(jac, 0, ctrl.tf)["bytes"] == pytest.approx(
        np.mean(jac.messages) * ctrl.tf * 8)


def test_cooperative_sensitivity_is_the_neighbours_predictor(chain3):
    cfg, ctrl, exp = chain3
    ctl = CoupledController("iv", ArchitectureConfig("distributed", cooperative=True),
                            cfg.neighbours, ctrl, exp.u, exp.w, exp.y)
    mid = ctl.agents[1]
    # zone 2's plan moved by 1 K at step k+3: agent 1's prediction moves by S[:, 2] K
    S = sensitivity(mid, 2, ctrl)
    p0 = np.zeros(mid.base.F.shape[1])
    t, tf, nw = ctrl.tini, ctrl.tf, 4  # w of the middle zone: ambient, solar, zones 1 and 3
    p1 = p0.copy()
    p1[t * (1 + nw + 1) + 3 * nw + 3] = 1.0 / float(mid.model.norm.w_std[3])
    dy = (mid.base.predict(p1, np.zeros(tf)) - mid.base.predict(p0, np.zeros(tf)))
    assert np.allclose(dy * mid.scale()[1], S[:, 2], rtol=1e-12, atol=1e-15)
    assert np.all(S[:, -1] == 0)  # the neighbour's last planned temperature is never used
    # a neighbour heats its zone: the zones next to it warm up (positive, delayed response)
    assert S[0, 0] >= 0 and S[1:, 0].sum() > 0


def test_cooperation_closes_more_of_the_gap(chain3):
    cfg, ctrl, exp = chain3
    J = {name: coupled_kpis(run_controller(exp, "arx", arch, ctrl, 36), 6, ctrl.tf)["J"]
         for name, arch in {"dec": ArchitectureConfig("decentralized"),
                            "coop": ArchitectureConfig("distributed", cooperative=True),
                            "cen": ArchitectureConfig("centralized")}.items()}
    assert J["cen"] < J["dec"] and J["coop"] < J["dec"]


def test_without_coupling_a_zone_does_not_depend_on_the_others():
    ctrl = ControllerConfig(ident_steps=400)
    u = {}
    for n in (2, 3):
        cfg = CoupledConfig(zones=n, kappa=0.0)
        exp = identify(cfg, ctrl, 20)
        u[n] = run_controller(exp, "op", ArchitectureConfig("decentralized"), ctrl, 20).u[:, 0]
    assert np.array_equal(u[2], u[3])


def test_agents_and_their_data():
    nb = CoupledConfig(zones=4, topology="four_room").neighbours
    assert [a.zones for a in agents_of("centralized", nb)] == [(0, 1, 2, 3)]
    assert [a.coupled for a in agents_of("decentralized", nb)] == [(), (), (), ()]
    assert [a.coupled for a in agents_of("distributed", nb)] == list(nb)
    ctrl = ControllerConfig()
    assert hankel_rows(ctrl, 1, 2, 1) == 168  # the single-zone H-hat: 4 Tini + 3 Tf
    assert hankel_rows(ctrl, 4, 2, 4) == 6 * 10 + 48 * 6
    x = excitations(ctrl, 3)
    assert x.shape == (ctrl.ident_steps, 3)
    assert np.linalg.matrix_rank(np.corrcoef(x.T)) == 3  # independent heaters


@pytest.mark.parametrize("kwargs,match", [
    ({"architecture": "federated"}, "unknown architecture 'federated'"),
    ({"rounds": 0}, "rounds=0: expected a whole number >= 1"),
    ({"tolerance": -1.0}, "tolerance=-1.0"),
    ({"tolerance": float("nan")}, "tolerance=nan"),
    ({"architecture": "centralized", "cooperative": True}, "expected architecture 'distributed'"),
    ({"damping": 0.0}, r"damping=0.0: expected a share in \(0, 1\]"),
])
def test_bad_architecture_is_refused_by_name(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        ArchitectureConfig(**kwargs)


def test_neighbour_plans_take_only_good_plans_of_neighbours_and_keep_the_last_good_one():
    tf = 5
    box = NeighbourPlans(1, (0, 2), tf)
    measured = np.array([20.0, 21.0])
    assert np.array_equal(box.view(10, measured), np.array([[20.0, 21.0]] * tf))  # none yet
    good = np.arange(tf, dtype=float)
    assert box.offer(0, 10, good)
    # a zone that is not a neighbour, a wrong length, a NaN, an older plan: counted, ignored
    assert not box.offer(3, 10, good + 100)
    assert not box.offer(1, 10, good + 100)  # its own zone is not a neighbour either
    assert not box.offer(2, 10, np.ones(tf + 1))
    assert not box.offer(0, 11, np.full(tf, np.nan))
    assert box.offer(0, 11, good + 1)
    assert not box.offer(0, 9, good + 100)
    assert box.rejected == {"foreign": 2, "length": 1, "non_finite": 1, "old": 1}
    v = box.view(11, measured)
    assert np.array_equal(v[:, 0], good + 1) and np.all(v[:, 1] == 21.0)
    # a plan of step 11 seen at 12: shifted by one (last value held); at 14 a late exchange
    assert np.array_equal(box.view(12, measured)[:, 0], np.array([2, 3, 4, 5, 5.0]))
    assert box.stale == 0
    assert np.array_equal(box.view(14, measured)[:, 0], np.array([4, 5, 5, 5, 5.0]))
    assert box.stale == 1
    assert np.all(box.view(30, measured)[:, 0] == 5.0)


def test_a_foreign_plan_does_not_change_a_zones_commands(chain3):
    cfg, ctrl, exp = chain3
    arch = ArchitectureConfig("distributed")
    runs = []
    for intrude in (False, True, "neighbour"):
        ctl = CoupledController("iv", arch, cfg.neighbours, ctrl, exp.u, exp.w, exp.y)
        b = exp.building
        T, t, tf = ctrl.ident_steps, ctrl.tini, ctrl.tf
        refs = cfg.setpoints(np.arange(T, T + tf + 2))
        hist = (exp.u[-t:], exp.w[-t:], exp.y[-t - 1:])
        ctl.step(T, *hist, b.w[T:T + tf, :2], refs[1:tf + 1])
        if intrude is True:  # zone 3 is no neighbour of zone 1: its "plan" must not reach it
            assert not ctl.agents[0].inbox.offer(2, T, np.full(tf, 40.0))
        elif intrude:  # the same plan from zone 2, its neighbour, is used
            assert ctl.agents[0].inbox.offer(1, T, np.full(tf, 40.0))
        s = ctl.step(T + 1, *hist, b.w[T + 1:T + 1 + tf, :2], refs[2:tf + 2])
        runs.append(s.u)
    assert np.array_equal(runs[0], runs[1])
    assert runs[2][0] != runs[0][0]
