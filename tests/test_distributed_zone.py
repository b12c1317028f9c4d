# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""One zone's distributed controller (deepc_ros/control/distributed.py), the zone nodes' core.

* N zone controllers fed step by step with what each zone's node receives (its measurement,
  its neighbours' measurements, the forecast, its neighbours' plans of the step before) equal
  the offline coupled closed loop of the distributed architecture, bit for bit, also when a
  neighbour's plan of step k comes before the zone has run step k;
* a plan that does not come is counted late and the older plan is used, shifted; a foreign,
  wrong-length or non-finite plan is counted and changes no command;
* a method swap at run time takes effect at the next step, with the data and plans kept;
* a zone without neighbours, a neighbour outside the building, an unknown method: refused.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from deepc_ros.config import ConfigError
from deepc_ros.control.distributed import DistributedZoneController
from deepc_ros.control.multizone import ArchitectureConfig
from deepc_ros.control.settings import ControllerConfig
from deepc_ros.sim.coupled import CoupledBuilding, CoupledConfig
from deepc_ros.sim.coupled_loop import identify, run_controller

CTRL = ControllerConfig(ident_steps=200, tini=4, tf=12, method="arx")
STEPS = 24


def zone_controllers(cfg: CoupledConfig, ctrl: ControllerConfig):
    """One controller per zone: its excitation seed and reference as the zones' rule gives."""
    return [DistributedZoneController(i, cfg.neighbours[i], cfg.zones,
                                      replace(ctrl, excitation_seed=ctrl.excitation_seed + i,
                                              reference=cfg.reference(i)))
            for i in range(cfg.zones)]


def run_zones(cfg, ctrl, steps, drop=None, tamper=None, swap=None, eager=False, lose=None):
    """The zone controllers on the coupled building, each step's plans passed to neighbours.

    ``drop(k, sender, receiver)`` True: that plan is not delivered; ``tamper(k)`` may return
    extra (receiver, sender, step, plan) offers after the step's own; ``swap`` = (k, zone,
    method). ``eager``: each zone's plan reaches its neighbours as soon as it is made, before
    the zones after it in the loop have run the step (a neighbour a step ahead). ``lose(k,
    sender, receiver)`` True: the sender zone's measurement of step k does not reach the
    receiver zone's controller (NaN).
    """
    T = ctrl.ident_steps
    b = CoupledBuilding(cfg, T + steps, horizon=ctrl.tf)
    zs = zone_controllers(cfg, ctrl)
    u_log, y_log, plans = [], [], []
    for k in range(T + steps):
        if swap is not None and k == swap[0]:
            zs[swap[1]].set_method(swap[2])
        obs = b.observe()
        out = []

        def send(s, z):
            if s.y_plan.size == 0:
                return
            for j in z.neighbours:
                if drop is None or not drop(k, z.zone, j):
                    zs[j].offer_plan(z.zone, k, s.y_plan)
        for z in zs:
            y_nb = obs.y_measured[list(z.neighbours)].copy()
            if lose is not None:
                y_nb[[lose(k, j, z.zone) for j in z.neighbours]] = np.nan
            out.append(z.step(k, obs.y_measured[z.zone], y_nb, obs.forecast))
            if eager:
                send(out[-1], z)
        if not eager:
            for s, z in zip(out, zs):
                send(s, z)
        if tamper is not None:
            for receiver, sender, step, plan in tamper(k):
                zs[receiver].offer_plan(sender, step, plan)
        u = np.array([s.u for s in out])
        b.step(u)
        if k >= T:
            u_log.append(u)
            y_log.append(obs.y_true)
            plans.append([s.y_plan for s in out])
    return np.array(u_log), np.array(y_log), zs


@pytest.mark.parametrize("zones,topology,method,eager", [
    (2, "chain", "arx", False), (4, "four_room", "iv", False), (4, "chain", "arx", True)])
def test_zone_controllers_equal_the_offline_distributed_loop(zones, topology, method, eager):
    cfg = CoupledConfig(zones=zones, topology=topology, kappa=0.3)
    ctrl = replace(CTRL, method=method)
    exp = identify(cfg, ctrl, STEPS)
    tr = run_controller(exp, method, ArchitectureConfig("distributed"), ctrl, STEPS)
    u, y, zs = run_zones(cfg, ctrl, STEPS, eager=eager)
    assert np.array_equal(u, tr.u)
    assert np.array_equal(y, tr.y_true)
    assert all(z.late == 0 and sum(z.rejected.values()) == 0 for z in zs)


def test_a_late_plan_is_counted_and_the_older_one_used():
    cfg = CoupledConfig(zones=3, kappa=0.3)
    T = CTRL.ident_steps
    lost = T + 5
    u0, _, _ = run_zones(cfg, CTRL, STEPS)
    u1, _, zs = run_zones(cfg, CTRL, STEPS, drop=lambda k, s, r: k == lost and s == 0)
    assert zs[1].late == 1 and zs[0].late == 0 and zs[2].late == 0
    assert zs[1].inbox.stale == 1  # its view of zone 1 at step lost + 1 was shifted twice
    # nothing changed before the loss reached a command
    assert np.array_equal(u1[:lost - T + 1], u0[:lost - T + 1])
    assert not np.array_equal(u1[lost - T + 1], u0[lost - T + 1])


def test_foreign_and_bad_plans_are_counted_and_change_no_command():
    cfg = CoupledConfig(zones=3, kappa=0.3)
    T = CTRL.ident_steps
    bad = np.full(CTRL.tf, 35.0)

    def tamper(k):
        if k < T:
            return []
        # to zone 1: from zone 3 (no neighbour of it), a short and a non-finite plan of zone 2;
        # to zone 2: an old plan of zone 1
        return [(0, 2, k, bad), (0, 1, k, bad[:-1]), (0, 1, k, np.full(CTRL.tf, np.nan)),
                (1, 0, k - 5, bad)]

    u0, y0, _ = run_zones(cfg, CTRL, STEPS)
    u1, y1, zs = run_zones(cfg, CTRL, STEPS, tamper=tamper)
    assert np.array_equal(u1, u0) and np.array_equal(y1, y0)
    assert zs[0].rejected["foreign"] == STEPS  # zone 3 offers to zone 1 every step
    assert zs[0].rejected["length"] == STEPS and zs[0].rejected["non_finite"] == STEPS
    assert zs[1].rejected["old"] == STEPS


def test_method_swap_at_run_time():
    cfg = CoupledConfig(zones=2, kappa=0.3)
    T = CTRL.ident_steps
    k_swap = T + 10
    u0, _, _ = run_zones(cfg, CTRL, STEPS)
    u1, _, zs = run_zones(cfg, CTRL, STEPS, swap=(k_swap, 1, "iv"))
    assert zs[1].method == "iv" and zs[0].method == "arx"
    assert np.array_equal(u1[:k_swap - T], u0[:k_swap - T])
    assert not np.isclose(u1[k_swap - T, 1], u0[k_swap - T, 1])
    with pytest.raises(ConfigError, match="no_such"):
        zs[0].set_method("no_such")
    assert zs[0].method == "arx"


@pytest.mark.parametrize("zone,neighbours,match", [
    (0, (), "no neighbour"), (0, (4,), "neighbour zone 5"), (0, (0,), "neighbour zone 1"),
    (3, (1,), "zone 4: expected a zone of 1..2")])
def test_bad_zone_is_refused_by_name(zone, neighbours, match):
    with pytest.raises(ConfigError, match=match):
        DistributedZoneController(zone, neighbours, 2, CTRL)


def test_coupled_zones_params_give_each_zone_its_seed_set_points_and_the_layout(tmp_path):
    import yaml

    from deepc_ros.ros.zones import coupled_zones_params, main

    doc = coupled_zones_params(4, kappa=1.0, topology="four_room", excitation_seed=5,
                               method="iv")
    cfg = CoupledConfig(zones=4, topology="four_room", kappa=1.0)
    layout = {"zones": 4, "topology": "four_room", "partitions": "", "kappa": 1.0}
    assert doc["/building"]["ros__parameters"] == layout
    for i in range(1, 5):
        p = doc[f"/zone_{i:02d}/controller"]["ros__parameters"]
        assert {k: p[k] for k in layout} == layout
        assert p["zone"] == i and p["excitation_seed"] == 4 + i and p["method"] == "iv"
        ref = cfg.reference(i - 1)
        assert p["reference"]["day_setpoint"] == ref.day_setpoint
        assert p["reference"]["night_setpoint"] == ref.night_setpoint
    assert doc["/zone_01/controller"]["ros__parameters"]["reference"]["day_setpoint"] != \
        doc["/zone_02/controller"]["ros__parameters"]["reference"]["day_setpoint"]
    out = tmp_path / "z.yaml"
    assert main(["4", "--coupled", "--coupling", "0.3", "--out", str(out)]) == 0
    assert yaml.safe_load(out.read_text())["/zone_03/controller"]["ros__parameters"]["zone"] == 3
    assert main(["4", "--coupled", "--coupling", "-2", "--out", str(out)]) == 2
    with pytest.raises(ConfigError, match=r"partition \(5, 6\) names zone 5, which does not exist"):
        coupled_zones_params(4, partitions="1-2,5-6")


def test_a_neighbour_temperature_that_does_not_come_is_substituted_and_counted():
    cfg = CoupledConfig(zones=2, kappa=0.3)
    T = CTRL.ident_steps
    zs = zone_controllers(cfg, CTRL)
    b = CoupledBuilding(cfg, T + 3, horizon=CTRL.tf)
    plans = {}
    for k in range(T + 3):
        obs = b.observe()
        lost = k in (5, T + 2)  # zone 2's measurement does not reach zone 1
        out = []
        for z in zs:
            y_nb = obs.y_measured[list(z.neighbours)].copy()
            if lost and z.zone == 0:
                y_nb[:] = np.nan
            out.append(z.step(k, obs.y_measured[z.zone], y_nb, obs.forecast))
        for s, z in zip(out, zs):
            if s.y_plan.size:
                plans[(z.zone, k)] = s.y_plan
                zs[1 - z.zone].offer_plan(z.zone, k, s.y_plan)
        if k == 5:  # identification: zone 2's last temperature held in zone 1's data
            assert zs[0]._Y[5, 1] == zs[0]._Y[4, 1]
        b.step(np.array([s.u for s in out]))
    assert zs[0].substituted == 2 and zs[1].substituted == 0
    # closed loop: zone 2's plan of the step before gave zone 1 its temperature of step T + 2
    assert zs[0]._hy[-1][1] == plans[(1, T + 1)][0]
    # step 0, before any temperature of the neighbour: the zone's own is held for it
    z0 = zone_controllers(cfg, CTRL)[0]
    z0.step(0, 20.5, [np.nan], np.zeros((CTRL.tf, 2)))
    assert z0._Y[0, 1] == 20.5 and z0.substituted == 1
