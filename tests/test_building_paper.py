# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""The simulated building against the paper's printed model, and its steady-state gains.

The matrices below are copied by hand from the paper (Koch and Jones, Sec. III, eq. buildEq to
eq. buildC), not from deepc_ros/sim/building.py, so a wrong digit in the plant fails here
without any digest. The steady-state gains are the ones config/building.yaml states.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from deepc_ros.config import PlantConfig
from deepc_ros.sim import building

ROOT = Path(__file__).resolve().parents[1]

# eq. buildEq: x_{k+1} = A x_k + B u_k + E w_k, 10-minute step; A as printed
PAPER_A = [[0.8511, 0.0541, 0.0707],
           [0.1293, 0.8635, 0.0055],
           [0.0989, 0.0032, 0.7541]]
# eq. buildEq: B = [0.0035 0.0003 0.0002]^T
PAPER_B = [0.0035, 0.0003, 0.0002]
# eq. buildEq: E = 10^-3 [...]; the printed entries before the factor 10^-3
PAPER_E_MILLI = [[22.2170, 1.7912, 42.2123],
                 [1.5376, 0.6944, 2.9214],
                 [103.1813, 0.1032, 196.0444]]
# eq. buildC: y_k = C x_k, C = [1 0 0]
PAPER_C = [1.0, 0.0, 0.0]

# config/building.yaml: steady-state gains of the zone temperature C (I - A)^-1 [B E], as printed
# there (3 significant digits): heating K/W, ambient K/K, solar K per W/m2, internal gains K/unit
YAML_GAINS = {"heating": 0.0546, "ambient": 0.792, "solar": 0.0312, "internal gains": 1.51}

COEFFICIENTS = ([("A", (i, j)) for i in range(3) for j in range(3)]
                + [("B", (i,)) for i in range(3)]
                + [("E", (i, j)) for i in range(3) for j in range(3)]
                + [("C", (i,)) for i in range(3)])


def _paper(name: str) -> np.ndarray:
    if name == "E":
        return 1e-3 * np.array(PAPER_E_MILLI)
    return np.array({"A": PAPER_A, "B": PAPER_B, "C": PAPER_C}[name], dtype=float)


@pytest.mark.parametrize("name, idx", COEFFICIENTS,
                         ids=[f"{n}{''.join(str(i + 1) for i in idx)}" for n, idx in COEFFICIENTS])
def test_each_printed_coefficient(name, idx):
    """Every one of the 24 printed entries of A, B, E and C, one test each.

    The comparison is to the last float bit of the printed decimal (both sides are the same
    literal, E both times 10^-3 times it), far inside the 1 % error it must catch.
    """
    assert np.shape(getattr(building, name)) == _paper(name).shape
    got = float(getattr(building, name)[idx])
    want = float(_paper(name)[idx])
    assert got == pytest.approx(want, rel=1e-12, abs=0.0), (name, idx, got, want)


def _zone_gains(A: np.ndarray, B: np.ndarray, E: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The zone temperature's steady-state gains C (I - A)^-1 [B E].

    In the order heating, ambient, solar, internal gains.
    """
    M = np.linalg.inv(np.eye(3) - A)
    return C @ M @ np.column_stack([B, E])


def test_paper_model_gives_the_gains_config_states():
    """The hand-copied model gives the gains config/building.yaml prints, to its 3 digits."""
    g = _zone_gains(_paper("A"), _paper("B"), _paper("E"), _paper("C"))
    for value, (what, printed) in zip(g, YAML_GAINS.items()):
        digits = 10.0 ** (np.floor(np.log10(printed)) - 2)  # the printed last digit
        assert abs(value - printed) <= 0.5 * digits, (what, value, printed)


def test_config_states_those_gains():
    """config/building.yaml's comment states the four gains (the numbers above)."""
    text = (ROOT / "config" / "building.yaml").read_text()
    line = next(t for t in text.splitlines() if t.lstrip("# ").startswith("heating"))
    numbers = [float(v) for v in re.findall(r"\d+\.\d+", line)]
    assert numbers == list(YAML_GAINS.values())


def test_plant_steady_state_gains_from_its_model():
    """The package's model (its A, B, E, C and its equilibrium) gives the printed gains."""
    g = _zone_gains(building.A, building.B, building.E, building.C)
    for value, (what, printed) in zip(g, YAML_GAINS.items()):
        digits = 10.0 ** (np.floor(np.log10(printed)) - 2)
        assert abs(value - printed) <= 0.5 * digits, (what, value, printed)
    # equilibrium() is (I - A)^-1 (B u + E w): its zone temperature is the gains' sum
    u, w = 250.0, np.array([-3.0, 120.0, 0.4])
    expected = g[0] * u + g[1:] @ w
    assert building.C @ building.equilibrium(u, w) == pytest.approx(expected, rel=1e-12)
    # a zone twice as large: B / 2, so the heating gain halves and the rest is unchanged
    assert building.C @ building.equilibrium(u, w, size=2.0) == pytest.approx(
        g[0] * u / 2 + g[1:] @ w, rel=1e-12)


def test_plant_steps_with_the_paper_matrices():
    """BuildingPlant.step is eq. buildEq with the printed matrices, observe() is eq. buildC."""
    plant = building.BuildingPlant(PlantConfig(noise_amplitude=0.0), n_steps=3, horizon=4)
    x = np.array([20.0, 18.5, 7.0])
    plant.x = x.copy()
    plant.w[0] = [-2.0, 300.0, 1.0]
    assert plant.observe().y_true == pytest.approx(x[0], rel=1e-15)  # C = [1 0 0]
    plant.step(400.0)
    expected = (_paper("A") @ x + _paper("B") * 400.0 + _paper("E") @ np.array([-2.0, 300.0, 1.0]))
    np.testing.assert_allclose(plant.x, expected, rtol=1e-12, atol=0)


def test_plant_settles_to_the_steady_state_gains():
    """Held constant, the simulated zone settles at the gains times the inputs (from 0 K)."""
    plant = building.BuildingPlant(PlantConfig(noise_amplitude=0.0, initial_input=0.0),
                                   n_steps=2000, horizon=1)
    w = np.array([2.0, 50.0, 0.5])
    plant.w[:] = w
    plant.x = np.zeros(3)
    for _ in range(2000):  # slowest pole 0.960 per step: 0.96^2000 is about 1e-35
        plant.step(300.0)
    g = _zone_gains(_paper("A"), _paper("B"), _paper("E"), _paper("C"))
    assert plant.y_true == pytest.approx(g[0] * 300.0 + g[1:] @ w, rel=1e-9)
