# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The coupled building (deepc_ros/sim/coupled.py): its model, its discretisation, its bad input.

* the continuous zone model from the printed discrete one by the matrix logarithm: expm gives the
  printed matrices back, the heater enters the air node, C_air and UA as derived independently;
* the coupled system is the exact zero-order hold of the stacked continuous system (checked
  against a fine integration of the continuous equations), not the zones discretised apart and
  coupled afterwards; its Laplacian conserves heat;
* kappa = 0 reproduces N independent copies of today's BuildingPlant to 1e-12 (through the
  printed matrices and through the logarithm's round trip);
* topologies chain(2..16) and the 4-room layout; bad topology, zones, kappa: clear errors.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from deepc_ros.config import ConfigError, PlantConfig
from deepc_ros.sim.building import A, B, E, BuildingPlant
from deepc_ros.sim.coupled import (CoupledBuilding, CoupledConfig, continuous_zone,
                                   coupled_matrices, edges, laplacian, zone_air_capacity, zone_ua)


def test_continuous_zone_round_trip_and_rc_structure():
    Ac, Bc, Ec = continuous_zone()
    assert np.max(np.abs(scipy.linalg.expm(Ac * 600.0) - A)) < 1e-14
    # the zero-order hold of (Ac, Bc, Ec) gives the printed B and E back
    M = np.zeros((7, 7))
    M[:3, :3], M[:3, 3], M[:3, 4:] = Ac, Bc, Ec
    X = scipy.linalg.expm(M * 600.0)
    assert np.max(np.abs(X[:3, 3] - B)) < 1e-15
    assert np.max(np.abs(X[:3, 4:] - E)) < 1e-15
    # the heater heats the air node only: the zero-order hold of a heater entering the air node
    # alone, rounded to the 4 decimals the paper prints, is the printed B (whose wall entries
    # 0.0003 and 0.0002 are the heat the air passes on within the step), and the continuous
    # wall entries are no larger than what a change of B by half its last digit makes of them
    M[:3, 3] = [Bc[0], 0.0, 0.0]
    assert np.array_equal(np.round(scipy.linalg.expm(M * 600.0)[:3, 3], 4), B)
    half_digit = np.abs(np.linalg.solve(A - np.eye(3), Ac)) @ np.full(3, 0.5e-4)
    assert abs(Bc[1]) < half_digit[1] and abs(Bc[2]) < half_digit[2]
    # the air node is tied to both walls (positive off-diagonal coupling)
    assert Ac[0, 1] > 0 and Ac[0, 2] > 0 and Ac[1, 0] > 0 and Ac[2, 0] > 0
    assert zone_air_capacity() == pytest.approx(158.1e3, rel=1e-3)  # J/K
    assert zone_ua() == pytest.approx(18.3, rel=3e-3)  # W/K


def _fine_simulation(cfg: CoupledConfig, x0: np.ndarray, u: np.ndarray, w: np.ndarray):
    """One 600 s step of the continuous coupled equations, integrated independently (RK45)."""
    Ac, Bc, Ec = continuous_zone()
    n = cfg.zones
    K = cfg.kappa * zone_ua()
    C_air = 1.0 / Bc[0]
    ap = [cfg.aperture(i) for i in range(n)]

    def f(_t, x):
        dx = np.empty_like(x)
        for i in range(n):
            xi = x[3 * i:3 * i + 3]
            wi = w * np.array([1.0, ap[i], 1.0])
            dx[3 * i:3 * i + 3] = Ac @ xi + Bc * u[i] + Ec @ wi
        for i, j in cfg.edges:  # C_air dT_i/dt += K (T_j - T_i)
            q = K * (x[3 * j] - x[3 * i]) / C_air
            dx[3 * i] += q
            dx[3 * j] -= q
        return dx
    sol = scipy.integrate.solve_ivp(f, (0.0, 600.0), x0, rtol=1e-11, atol=1e-11)
    return sol.y[:, -1]


@pytest.mark.parametrize("topology,n", [("chain", 3), ("four_room", 4)])
def test_exact_zero_order_hold_of_the_stacked_system(topology, n):
    cfg = CoupledConfig(zones=n, topology=topology, kappa=1.0)
    Ad, Bd, Ed = coupled_matrices(cfg)
    rng = np.random.default_rng(3)
    x0 = 15 + 5 * rng.random(3 * n)
    u = 600 * rng.random(n)
    w = np.array([2.0, 300.0, 1.0])
    ref = _fine_simulation(cfg, x0, u, w)
    assert np.max(np.abs(Ad @ x0 + Bd @ u + Ed @ w - ref)) < 1e-7
    # discretising the zones apart and adding the coupling afterwards is a different system
    apart = np.kron(np.eye(n), A)
    L = laplacian(cfg.edges, n, cfg.kappa * zone_ua())
    for i in range(n):
        for j in range(n):
            apart[3 * i, 3 * j] -= 600.0 * L[i, j] / zone_air_capacity()
    assert np.max(np.abs(apart @ x0 - Ad @ x0)) > 1e-3


def test_coupling_carries_heat_from_warm_to_cold_and_conserves_it():
    cfg = CoupledConfig(zones=2, kappa=1.0, apertures=(1.0,))
    b = CoupledBuilding(cfg, 10)
    free = CoupledBuilding(CoupledConfig(zones=2, kappa=0.0, apertures=(1.0,)), 10)
    w = np.array([0.0, 0.0, 0.0])
    x = b.equilibrium(np.array([600.0, 0.0]), w)
    x0 = free.equilibrium(np.array([600.0, 0.0]), w)
    # zone 2 unheated is warmer next to a heated zone, zone 1 cooler
    assert x[3] > x0[3] + 1.0 and x[0] < x0[0] - 1.0
    # identical zones at identical inputs: the partition carries nothing
    xs = b.equilibrium(np.array([300.0, 300.0]), w)
    assert abs(xs[0] - xs[3]) < 1e-9
    L = laplacian(cfg.edges, 2, 5.0)
    assert np.allclose(L.sum(axis=0), 0) and np.allclose(L, L.T)


@pytest.mark.parametrize("exact", [True, False])
def test_kappa_zero_reproduces_independent_zones(exact):
    n, steps = 3, 400
    seed = 4
    cfg = CoupledConfig(zones=n, kappa=0.0, apertures=(1.0, 0.3), plant=PlantConfig(seed=seed))
    b = CoupledBuilding(cfg, steps)
    if not exact:
        b.Ad, b.Bd, b.Ed = coupled_matrices(cfg, exact_uncoupled=False)
        assert np.max(np.abs(b.Ad - np.kron(np.eye(n), A))) > 0  # not bit for bit
    b.reset()
    singles = []
    for i in range(n):
        p = BuildingPlant(PlantConfig(seed=seed + i), steps)
        p.w = b.w.copy()  # the building's weather; zone i's solar through its aperture
        p.w[:, 1] *= cfg.aperture(i)
        p.reset()
        singles.append(p)
    rng = np.random.default_rng(0)
    u = 600 * rng.random((steps, n))
    for k in range(steps):
        obs = b.observe()
        for i, p in enumerate(singles):
            o = p.observe()
            assert abs(obs.y_true[i] - o.y_true) < 1e-12
            assert abs(obs.y_measured[i] - o.y_measured) < 1e-12
            p.step(float(u[k, i]))
        b.step(u[k])
    # zone 1 (aperture 1, seed) is exactly the single-zone plant of that seed
    ref = BuildingPlant(PlantConfig(seed=seed), steps)
    assert np.array_equal(ref.w, singles[0].w)


def test_topologies():
    assert edges("chain", 2) == ((0, 1),)
    assert edges("chain", 16)[-1] == (14, 15) and len(edges("chain", 16)) == 15
    assert edges("four_room", 4) == ((0, 1), (0, 3), (1, 2), (1, 3), (2, 3))
    cfg = CoupledConfig(zones=4, topology="four_room")
    assert cfg.neighbours == ((1, 3), (0, 2, 3), (1, 3), (0, 1, 2))
    assert CoupledConfig(zones=3, partitions=((1, 2), (3, 2))).edges == ((0, 1), (1, 2))


@pytest.mark.parametrize("kwargs,match", [
    ({"topology": "ring"}, "unknown topology 'ring'"),
    ({"zones": 1}, "zones=1 for a chain: expected 2..16"),
    ({"zones": 17}, "zones=17 for a chain"),
    ({"zones": 3, "topology": "four_room"}, "exactly 4 rooms"),
    ({"zones": 3, "partitions": ((1, 4),)}, "names zone 4, which does not exist"),
    ({"zones": 3, "partitions": ((2, 2),)}, "joins zone 2 to itself"),
    ({"kappa": -0.1}, "kappa=-0.1: expected a finite coupling >= 0"),
    ({"kappa": math.inf}, "kappa=inf"),
    ({"kappa": math.nan}, "kappa=nan"),
    ({"apertures": (1.2,)}, "aperture 1.2"),
])
def test_bad_building_is_refused_by_name(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        CoupledConfig(**kwargs)


def test_bad_heating_powers_are_refused():
    b = CoupledBuilding(CoupledConfig(zones=2), 3)
    with pytest.raises(ValueError, match="expected 2 finite numbers"):
        b.step(np.array([1.0, math.nan]))
    with pytest.raises(ValueError, match="expected 2 finite numbers"):
        b.step(np.array([1.0, 2.0, 3.0]))
