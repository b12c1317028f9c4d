"""Identification experiment: excitation signal, persistency-of-excitation check, normalisation.

The paper normalises all input and output data (offset removed, scaled to unit
standard deviation) with the statistics of the identification data; the same
normaliser is then applied to every online measurement and to the reference.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepc_ros.control.hankel import hankel


class IdentificationError(ValueError):
    """The identification data cannot support the requested predictor."""


def excitation_signal(n: int, u_min: float, u_max: float, seed: int,
                      hold_min: int = 1, hold_max: int = 6) -> np.ndarray:
    """Random multi-level signal in [u_min, u_max]: uniform levels held 1..6 steps.

    Deterministic for a seed, so the study and the controller node excite the
    plant identically.
    """
    rng = np.random.default_rng([seed, 7003])
    out = np.empty(n)
    i = 0
    while i < n:
        hold = int(rng.integers(hold_min, hold_max + 1))
        out[i:i + hold] = rng.uniform(u_min, u_max)
        i += hold
    return out


def check_persistent_excitation(u: np.ndarray, order: int, name: str = "u") -> None:
    """Raise unless H_order[u] has full row rank (u persistently exciting of that order)."""
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    cols = u.shape[0] - order + 1
    rows = order * u.shape[1]
    if cols < rows:
        raise IdentificationError(
            f"{name} has {u.shape[0]} samples: too short to be persistently exciting of order {order} "
            f"(needs at least {rows + order - 1})")
    h = hankel(u, order)
    rank = np.linalg.matrix_rank(h)
    if rank < rows:
        raise IdentificationError(
            f"{name} is not persistently exciting of order {order}: rank H_{order}[{name}] = {rank}, expected {rows}")


@dataclass(frozen=True)
class Normalizer:
    """Per-signal offset and scale from the identification data (paper, Sec. III)."""

    u_mean: float
    u_std: float
    w_mean: np.ndarray  # (2,)
    w_std: np.ndarray  # (2,)
    y_mean: float
    y_std: float

    @classmethod
    def from_data(cls, u: np.ndarray, w: np.ndarray, y: np.ndarray) -> "Normalizer":
        def std(x: np.ndarray, name: str) -> np.ndarray:
            s = np.std(x, axis=0)
            if np.any(s <= 0) or not np.all(np.isfinite(s)):
                raise IdentificationError(f"identification signal {name} is constant or not finite (std {s})")
            return s
        return cls(float(np.mean(u)), float(std(u, "u")), np.mean(w, axis=0), std(w, "w"),
                   float(np.mean(y)), float(std(y, "y")))

    def u(self, u: np.ndarray | float) -> np.ndarray:
        return (np.asarray(u, dtype=float) - self.u_mean) / self.u_std

    def w(self, w: np.ndarray) -> np.ndarray:
        return (np.asarray(w, dtype=float) - self.w_mean) / self.w_std

    def y(self, y: np.ndarray | float) -> np.ndarray:
        return (np.asarray(y, dtype=float) - self.y_mean) / self.y_std

    def u_phys(self, un: np.ndarray | float) -> np.ndarray:
        return np.asarray(un) * self.u_std + self.u_mean

    def y_phys(self, yn: np.ndarray | float) -> np.ndarray:
        return np.asarray(yn) * self.y_std + self.y_mean


@dataclass(frozen=True)
class IdentificationData:
    """Logged identification experiment in physical units.

    ``u[t]``, ``w[t]`` (ambient, solar) and ``y[t]`` for t = 0..T-1, plus
    ``y[T]``: the measurement that arrives with the first closed-loop step. The
    extra sample lets the Hankel matrices pair every input u_t with the output
    y_{t+1} it influences (see hankel.py).
    """

    u: np.ndarray  # (T,)
    w: np.ndarray  # (T, 2)
    y: np.ndarray  # (T+1,)

    def __post_init__(self) -> None:
        T = self.u.shape[0]
        if self.u.ndim != 1 or self.w.shape != (T, 2) or self.y.shape != (T + 1,):
            raise IdentificationError(
                f"identification data shapes u{self.u.shape}, w{self.w.shape}, y{self.y.shape}: "
                f"expected u(T,), w(T, 2), y(T+1,)")
        for name, x in (("u", self.u), ("w", self.w), ("y", self.y)):
            if not np.all(np.isfinite(x)):
                raise IdentificationError(f"identification signal {name} contains non-finite values")

    @property
    def T(self) -> int:
        return int(self.u.shape[0])

    def normalizer(self) -> Normalizer:
        return Normalizer.from_data(self.u, self.w, self.y[:self.T])
