# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""A building of N thermally coupled zones, each the paper's 3rd-order model (eq. buildEq).

The paper prints its zone model in discrete time only (10-minute zero-order hold). Its
continuous form is the inverse of the zero-order hold, the matrix logarithm:

    A_c = logm(A) / dt,   B_c = (A - I)^-1 A_c B,   E_c = (A - I)^-1 A_c E,

and it has the RC structure of a zone (air node tied to an internal and an external wall, the
heater entering the air node): the air node's heat capacity is C_air = 1 / B_c[0] (about
158 kJ/K) and the zone's effective conductance to ambient is UA = 1 / (steady-state gain of the
heater), about 18.3 W/K.

Adjacent zones i, j exchange heat through their partition, a conductance
K_ij = K_ji = kappa * UA between their air nodes:

    C_air dT_i/dt = ... + sum_j K_ij (T_j - T_i).

The N zones are stacked block-diagonally and the weighted graph Laplacian L of the partitions
(divided by C_air) is subtracted on the air nodes; the stacked continuous system is then
discretised exactly (zero-order hold over the 10-minute step, one matrix exponential of the whole
system). Discretising the zones separately and adding the coupling afterwards would be wrong: the
heat a partition carries within a step changes the walls' response in the same step.

With kappa = 0 (or a building without partitions) the printed discrete matrices are used as they
are, block-diagonally, so the building is exactly N independent copies of
:class:`deepc_ros.sim.building.BuildingPlant`; the logarithm's round trip reproduces them to
~1e-15 but not bit for bit.

Zones differ by their solar aperture (the share of the measured radiation that reaches the zone:
1.0 south, 0.3 north), taken in turn from :attr:`CoupledConfig.apertures`, and by their
set-point schedule (:attr:`CoupledConfig.references`); the weather (ambient, solar) is the
building's, the internal gains follow the office schedule in every zone, and each zone has its own
measurement noise (seed ``seed + i - 1`` for zone i, as :mod:`deepc_ros.ros.zones` seeds its zones).

Topologies: ``chain`` (zone i next to i + 1, 2 <= N <= 16) and ``four_room`` (4 rooms with
partitions 1-2, 1-4, 2-3, 2-4, 3-4, the multi-zone benchmark of Lian, Shi, Koch and Jones, IEEE
TCST 2023).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import scipy.linalg

from deepc_ros.config import DT_S, ConfigError, PlantConfig, ReferenceConfig
from deepc_ros.control.reference import setpoint
from deepc_ros.sim.building import A, B, E, N_MEASURED_W, disturbance_profile, measurement_noise

__all__ = [
    "TOPOLOGIES", "MAX_ZONES", "continuous_zone", "zone_air_capacity", "zone_ua", "edges",
    "check_edges", "neighbours", "laplacian", "CoupledConfig", "coupled_matrices",
    "CoupledObservation", "CoupledBuilding",
]

TOPOLOGIES: tuple[str, ...] = ("chain", "four_room")
MAX_ZONES = 16
FOUR_ROOM_EDGES: tuple[tuple[int, int], ...] = ((0, 1), (0, 3), (1, 2), (1, 3), (2, 3))
N_STATES = 3  # per zone: air, internal wall, external wall


@lru_cache(maxsize=None)
def _continuous(dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    Ac = scipy.linalg.logm(A)
    if np.iscomplexobj(Ac):
        # A has positive real eigenvalues: the principal logarithm is real up to rounding.
        Ac = np.real(Ac)
    Ac = Ac / dt_s
    AmI = A - np.eye(N_STATES)
    Bc = np.linalg.solve(AmI, Ac @ B)
    Ec = np.linalg.solve(AmI, Ac @ E)
    for a in (Ac, Bc, Ec):
        a.setflags(write=False)
    return Ac, Bc, Ec


def continuous_zone(dt_s: float = DT_S) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The continuous-time zone model behind eq. buildEq (the inverse of its zero-order hold).

    Parameters
    ----------
    dt_s : float, optional
        The step the printed matrices hold over [s].

    Returns
    -------
    tuple of numpy.ndarray
        (A_c [1/s], B_c [K/(W s)], E_c), with expm(A_c dt) = A.
    """
    return _continuous(float(dt_s))


def zone_air_capacity() -> float:
    """Heat capacity of a zone's air node, C_air = 1 / B_c[0] [J/K] (the heater heats the air).

    Returns
    -------
    float
        C_air [J/K].
    """
    return float(1.0 / continuous_zone()[1][0])


def zone_ua() -> float:
    """The zone's effective conductance to ambient UA = 1 / (steady-state heater gain) [W/K].

    The steady-state gain of the heater on the zone temperature is C (I - A)^-1 B (eq. buildEq).

    Returns
    -------
    float
        UA [W/K].
    """
    gain = float(np.linalg.solve(np.eye(N_STATES) - A, B)[0])
    return 1.0 / gain


def edges(topology: str, n: int) -> tuple[tuple[int, int], ...]:
    """The partitions of a topology: pairs (i, j), i < j, of 0-based zone indices.

    Parameters
    ----------
    topology : str
        ``chain`` or ``four_room``.
    n : int
        Number of zones (chain: 2..16; four_room: 4).

    Returns
    -------
    tuple of tuple of int
        The adjacent pairs.

    Raises
    ------
    ConfigError
        For an unknown topology or a zone count it does not have.
    """
    if topology not in TOPOLOGIES:
        raise ConfigError(f"unknown topology {topology!r}: expected one of {', '.join(TOPOLOGIES)}")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise ConfigError(f"zones={n!r}: expected a whole number")
    n = int(n)
    if topology == "chain":
        if not 2 <= n <= MAX_ZONES:
            raise ConfigError(f"zones={n} for a chain: expected 2..{MAX_ZONES}")
        return tuple((i, i + 1) for i in range(n - 1))
    if n != 4:
        raise ConfigError(f"zones={n} for four_room: the layout has exactly 4 rooms")
    return FOUR_ROOM_EDGES


def check_edges(pairs: tuple[tuple[int, int], ...], n: int) -> tuple[tuple[int, int], ...]:
    """Validate explicit partitions: each a pair of two different zones of 1..n (1-based).

    Parameters
    ----------
    pairs : tuple of tuple of int
        Partitions as 1-based zone pairs, e.g. ``((1, 2), (2, 3))``.
    n : int
        Number of zones.

    Returns
    -------
    tuple of tuple of int
        The pairs, 0-based and ordered (i < j), without duplicates.

    Raises
    ------
    ConfigError
        For a zone outside 1..n, a zone paired with itself or a malformed pair.
    """
    out: set[tuple[int, int]] = set()
    for p in pairs:
        if len(p) != 2 or not all(isinstance(z, (int, np.integer)) and not isinstance(z, bool)
                                  for z in p):
            raise ConfigError(f"partition {p!r}: expected a pair of zone numbers")
        a, b = int(p[0]), int(p[1])
        for z in (a, b):
            if not 1 <= z <= n:
                raise ConfigError(f"partition {p!r} names zone {z}, which does not exist: "
                                  f"expected zones 1..{n}")
        if a == b:
            raise ConfigError(f"partition {p!r} joins zone {a} to itself: expected two zones")
        out.add((min(a, b) - 1, max(a, b) - 1))
    return tuple(sorted(out))


def neighbours(pairs: tuple[tuple[int, int], ...], n: int) -> tuple[tuple[int, ...], ...]:
    """The zones next to each zone (0-based, ascending), from the partitions.

    Parameters
    ----------
    pairs : tuple of tuple of int
        0-based partitions.
    n : int
        Number of zones.

    Returns
    -------
    tuple of tuple of int
        ``neighbours[i]``: the zones sharing a partition with zone i.
    """
    nb: list[set[int]] = [set() for _ in range(n)]
    for i, j in pairs:
        nb[i].add(j)
        nb[j].add(i)
    return tuple(tuple(sorted(s)) for s in nb)


def laplacian(pairs: tuple[tuple[int, int], ...], n: int, conductance: float) -> np.ndarray:
    """The weighted graph Laplacian of the partitions, every partition of one conductance.

    Parameters
    ----------
    pairs : tuple of tuple of int
        0-based partitions.
    n : int
        Number of zones.
    conductance : float
        K_ij of every partition [W/K].

    Returns
    -------
    numpy.ndarray
        L (n, n): L_ii = sum_j K_ij, L_ij = -K_ij.
    """
    L = np.zeros((n, n))
    for i, j in pairs:
        L[i, j] -= conductance
        L[j, i] -= conductance
        L[i, i] += conductance
        L[j, j] += conductance
    return L


def _references_default() -> tuple[ReferenceConfig, ...]:
    # Zone 1 keeps the single-zone schedule; zone 2 is an office kept warmer by day and cooler at
    # night, so neighbouring zones differ in temperature and their partitions carry heat.
    return (ReferenceConfig(), ReferenceConfig(day_setpoint=22.0, night_setpoint=17.0,
                                               day_start_hour=8.0, day_end_hour=18.0))


@dataclass(frozen=True)
class CoupledConfig:
    """The coupled building: zones, partitions, coupling strength and what makes zones differ.

    Attributes
    ----------
    zones : int
        Number of zones (chain 2..16, four_room 4).
    topology : str
        ``chain`` or ``four_room``; ignored when ``partitions`` is given.
    partitions : tuple of tuple of int
        Explicit partitions as 1-based zone pairs; empty uses ``topology``.
    kappa : float
        Partition conductance relative to the zone's UA: K_ij = kappa * UA (>= 0, finite).
    apertures : tuple of float
        Solar aperture per zone (share of the measured radiation reaching it), taken in turn.
    references : tuple of ReferenceConfig
        Set-point schedule per zone, taken in turn (the comfort band is each one +- 1 K).
    plant : PlantConfig
        Scenario, seed (weather; zone i's noise uses ``seed + i - 1``), noise amplitude, initial
        input and weather of every zone (``size`` must be 1).

    Raises
    ------
    ConfigError
        On construction, for a topology naming a zone that does not exist, a bad zone count, a
        negative or non-finite kappa, an aperture outside [0, 1] or an empty list.
    """

    zones: int = 4
    topology: str = "chain"
    partitions: tuple[tuple[int, int], ...] = ()
    kappa: float = 0.3
    apertures: tuple[float, ...] = (1.0, 0.3)
    references: tuple[ReferenceConfig, ...] = field(default_factory=_references_default)
    plant: PlantConfig = field(default_factory=PlantConfig)

    def __post_init__(self) -> None:
        if isinstance(self.kappa, bool) or not isinstance(self.kappa, (int, float)):
            raise ConfigError(f"kappa={self.kappa!r}: expected a number >= 0")
        if not math.isfinite(self.kappa) or self.kappa < 0:
            raise ConfigError(f"kappa={self.kappa!r}: expected a finite coupling >= 0 "
                              "(partition conductance kappa * UA)")
        if self.partitions:
            if isinstance(self.zones, bool) or not isinstance(self.zones, int) \
                    or not 1 <= self.zones <= MAX_ZONES:
                raise ConfigError(f"zones={self.zones!r}: expected a whole number in "
                                  f"1..{MAX_ZONES}")
            check_edges(self.partitions, self.zones)
        else:
            edges(self.topology, self.zones)
        if not self.apertures or not self.references:
            raise ConfigError("apertures and references must each name at least one entry")
        for a in self.apertures:
            if not (isinstance(a, (int, float)) and 0.0 <= a <= 1.0):
                raise ConfigError(f"aperture {a!r}: expected a share of the radiation in [0, 1]")
        if self.plant.size != 1.0:
            raise ConfigError(f"plant.size={self.plant.size}: the coupled building's zones are "
                              "the paper's (size 1)")

    @property
    def edges(self) -> tuple[tuple[int, int], ...]:
        """The partitions, 0-based pairs (i < j)."""
        if self.partitions:
            return check_edges(self.partitions, self.zones)
        return edges(self.topology, self.zones)

    @property
    def neighbours(self) -> tuple[tuple[int, ...], ...]:
        """Each zone's neighbours, 0-based."""
        return neighbours(self.edges, self.zones)

    def aperture(self, i: int) -> float:
        """Solar aperture of zone i (0-based).

        Parameters
        ----------
        i : int
            Zone index.

        Returns
        -------
        float
            The aperture.
        """
        return float(self.apertures[i % len(self.apertures)])

    def reference(self, i: int) -> ReferenceConfig:
        """Set-point schedule of zone i (0-based).

        Parameters
        ----------
        i : int
            Zone index.

        Returns
        -------
        ReferenceConfig
            The schedule.
        """
        return self.references[i % len(self.references)]

    def setpoints(self, k: np.ndarray) -> np.ndarray:
        """Set points of every zone at steps k.

        Parameters
        ----------
        k : numpy.ndarray
            Steps, shape (n,).

        Returns
        -------
        numpy.ndarray
            Shape (n, zones) [degC].
        """
        k = np.asarray(k)
        return np.column_stack([setpoint(k, self.reference(i)) for i in range(self.zones)])


def coupled_matrices(cfg: CoupledConfig, dt_s: float = DT_S,
                     exact_uncoupled: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exact zero-order-hold discretisation of the coupled building.

    State x = [x_1; ...; x_N] (air, internal wall, external wall per zone), input u = heating
    power per zone [W], disturbance w = [ambient, solar, internal gains] shared by the zones (zone
    i's solar column scaled by its aperture).

    Parameters
    ----------
    cfg : CoupledConfig
        The building.
    dt_s : float, optional
        Step [s].
    exact_uncoupled : bool, optional
        Without coupling (kappa = 0 or no partitions) use the printed matrices of eq. buildEq as
        they are (False: through the logarithm and back, as for any kappa).

    Returns
    -------
    tuple of numpy.ndarray
        (A_d (3N, 3N), B_d (3N, N), E_d (3N, 3)).
    """
    n = cfg.zones
    pairs = cfg.edges
    ap = np.array([cfg.aperture(i) for i in range(n)])
    if exact_uncoupled and (cfg.kappa == 0.0 or not pairs) and dt_s == DT_S:
        Ad = np.kron(np.eye(n), A)
        Bd = np.kron(np.eye(n), B[:, None])
        Ed = np.vstack([E * np.array([1.0, ap[i], 1.0]) for i in range(n)])
        return Ad, Bd, Ed
    Ac, Bc, Ec = continuous_zone(DT_S)
    nx = N_STATES * n
    L = laplacian(pairs, n, cfg.kappa * zone_ua())
    air = np.zeros((nx, n))
    air[np.arange(n) * N_STATES, np.arange(n)] = 1.0
    Acc = np.kron(np.eye(n), Ac) - air @ L @ air.T / zone_air_capacity()
    Bcc = np.kron(np.eye(n), Bc[:, None])
    Ecc = np.vstack([Ec * np.array([1.0, ap[i], 1.0]) for i in range(n)])
    M = np.zeros((nx + n + 3, nx + n + 3))
    M[:nx, :nx] = Acc
    M[:nx, nx:nx + n] = Bcc
    M[:nx, nx + n:] = Ecc
    X = scipy.linalg.expm(M * dt_s)
    return X[:nx, :nx], X[:nx, nx:nx + n], X[:nx, nx + n:]


@dataclass
class CoupledObservation:
    """What the building shows at step k, before the inputs of step k are applied.

    Attributes
    ----------
    k : int
        Step.
    y_true : numpy.ndarray
        Zone temperatures [degC], shape (N,).
    y_measured : numpy.ndarray
        With each zone's measurement noise, shape (N,).
    w_measured : numpy.ndarray
        Ambient [degC] and solar [W/m2] at step k (the building's weather station), shape (2,).
    forecast : numpy.ndarray
        Ambient and solar for steps k .. k+horizon-1, shape (horizon, 2).
    """

    k: int
    y_true: np.ndarray
    y_measured: np.ndarray
    w_measured: np.ndarray
    forecast: np.ndarray


class CoupledBuilding:
    """Simulation of the coupled building: x_{k+1} = A_d x_k + B_d u_k + E_d w_k, y_k = x_air.

    Parameters
    ----------
    cfg : CoupledConfig
        The building.
    n_steps : int
        Steps the building can run.
    horizon : int, optional
        Forecast length (Tf).
    """

    def __init__(self, cfg: CoupledConfig, n_steps: int, horizon: int = 48) -> None:
        self.cfg = cfg
        self.n = cfg.zones
        self.n_steps = int(n_steps)
        self.horizon = int(horizon)
        total = self.n_steps + self.horizon + 1
        pc = cfg.plant
        if pc.weather_file:
            from deepc_ros.sim.weather import file_disturbances  # pvlib only for a weather file
            self.w = file_disturbances(pc.weather_file, pc.weather_start, total, pc.weather,
                                       with_gains=pc.scenario == "with_gains")
        else:
            self.w = disturbance_profile(total, pc.weather, pc.seed,
                                         with_gains=pc.scenario == "with_gains")
        self.noise = np.column_stack([measurement_noise(total, pc.noise_amplitude, pc.seed + i)
                                      for i in range(self.n)])
        self.Ad, self.Bd, self.Ed = coupled_matrices(cfg)
        self.C = np.zeros((self.n, N_STATES * self.n))
        self.C[np.arange(self.n), np.arange(self.n) * N_STATES] = 1.0
        self.reset()

    def equilibrium(self, u: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Steady state x = (I - A_d)^-1 (B_d u + E_d w).

        Parameters
        ----------
        u : numpy.ndarray
            Constant heating powers [W], shape (N,).
        w : numpy.ndarray
            Constant disturbances, shape (3,).

        Returns
        -------
        numpy.ndarray
            The state, shape (3N,).
        """
        return np.linalg.solve(np.eye(self.Ad.shape[0]) - self.Ad,
                               self.Bd @ np.asarray(u, float) + self.Ed @ np.asarray(w, float))

    def reset(self) -> None:
        """Back to step 0, at the equilibrium of ``plant.initial_input`` in every zone."""
        self.k = 0
        self.x = self.equilibrium(np.full(self.n, self.cfg.plant.initial_input), self.w[0])

    @property
    def y_true(self) -> np.ndarray:
        return self.C @ self.x

    def observe(self) -> CoupledObservation:
        """Measurements and the perfect weather forecast at the current step.

        Returns
        -------
        CoupledObservation
            What the controllers see (and the true temperatures).
        """
        k = self.k
        y = self.y_true
        return CoupledObservation(k, y, y + self.noise[k], self.w[k, :N_MEASURED_W].copy(),
                                  self.w[k:k + self.horizon, :N_MEASURED_W].copy())

    def step(self, u: np.ndarray) -> None:
        """Apply the heating powers over step k and advance to k + 1.

        Parameters
        ----------
        u : numpy.ndarray
            Heating power per zone [W], shape (N,).

        Raises
        ------
        ValueError
            If u is not N finite numbers.
        IndexError
            If the building is past its ``n_steps``.
        """
        u = np.asarray(u, dtype=float)
        if u.shape != (self.n,) or not np.all(np.isfinite(u)):
            raise ValueError(f"heating powers {u!r}: expected {self.n} finite numbers of W")
        if self.k >= self.n_steps:
            raise IndexError(f"building was built for {self.n_steps} steps; step {self.k} is "
                             "past its end")
        self.x = self.Ad @ self.x + self.Bd @ u + self.Ed @ self.w[self.k]
        self.k += 1
