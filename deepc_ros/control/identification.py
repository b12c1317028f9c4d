# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Identification experiment: excitation signal, persistency-of-excitation check, normalisation.

The paper normalises all input and output data (offset removed, scaled to unit
standard deviation) with the statistics of the identification data; the same
normaliser is then applied to every online measurement and to the reference.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deepc_ros.control.hankel import hankel

__all__ = [
    "IdentificationError", "excitation_signal", "check_persistent_excitation", "Normalizer",
    "IdentificationData",
]


class IdentificationError(ValueError):
    """The identification data cannot support the requested predictor."""


def excitation_signal(n: int, u_min: float, u_max: float, seed: int,
                      hold_min: int = 1, hold_max: int = 6) -> np.ndarray:
    """Random multi-level signal in [u_min, u_max]: uniform levels held hold_min..hold_max steps.

    Deterministic for a seed, so the study and the controller node excite the
    plant identically.

    Parameters
    ----------
    n : int
        Number of samples.
    u_min, u_max : float
        Range of the levels [W].
    seed : int
        Seed of the generator.
    hold_min, hold_max : int, optional
        Shortest and longest hold of one level, in steps.

    Returns
    -------
    numpy.ndarray
        The signal, shape (n,).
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
    """Check that H_order[u] (eq. Hu) has full row rank: u persistently exciting of that order.

    Parameters
    ----------
    u : numpy.ndarray
        Signal of shape (T,) or (T, m).
    order : int
        Required order (the Hankel depth L = Tini + Tf).
    name : str, optional
        Name of the signal in the error message.

    Returns
    -------
    None

    Raises
    ------
    IdentificationError
        If u is too short or the Hankel matrix is rank deficient.
    """
    u = np.asarray(u, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    cols = u.shape[0] - order + 1
    rows = order * u.shape[1]
    if cols < rows:
        raise IdentificationError(
            f"{name} has {u.shape[0]} samples: too short to be persistently exciting of "
            f"order {order} (needs at least {rows + order - 1})")
    h = hankel(u, order)
    rank = np.linalg.matrix_rank(h)
    if rank < rows:
        raise IdentificationError(
            f"{name} is not persistently exciting of order {order}: rank H_{order}[{name}] = "
            f"{rank}, expected {rows}")


@dataclass(frozen=True)
class Normalizer:
    """Per-signal offset and scale from the identification data (paper, Sec. III).

    Attributes
    ----------
    u_mean, u_std : float
        Mean and standard deviation of the input [W].
    w_mean, w_std : numpy.ndarray
        Per-channel mean and standard deviation of the disturbances, shape (2,).
    y_mean, y_std : float
        Mean and standard deviation of the output [degC].
    """

    u_mean: float
    u_std: float
    w_mean: np.ndarray  # (2,)
    w_std: np.ndarray  # (2,)
    y_mean: float
    y_std: float

    @classmethod
    def from_data(cls, u: np.ndarray, w: np.ndarray, y: np.ndarray) -> "Normalizer":
        """The normaliser of identification signals.

        Parameters
        ----------
        u : numpy.ndarray
            Input, shape (T,).
        w : numpy.ndarray
            Disturbances, shape (T, 2).
        y : numpy.ndarray
            Output, shape (T,).

        Returns
        -------
        Normalizer
            Means and standard deviations of the three signals.

        Raises
        ------
        IdentificationError
            If a signal is constant or not finite.
        """
        def std(x: np.ndarray, name: str) -> np.ndarray:
            s = np.std(x, axis=0)
            if np.any(s <= 0) or not np.all(np.isfinite(s)):
                raise IdentificationError(f"identification signal {name} is constant or not "
                                          f"finite (std {s})")
            return s
        return cls(float(np.mean(u)), float(std(u, "u")), np.mean(w, axis=0), std(w, "w"),
                   float(np.mean(y)), float(std(y, "y")))

    def u(self, u: np.ndarray | float) -> np.ndarray:
        """Normalise an input.

        Parameters
        ----------
        u : numpy.ndarray or float
            Input [W].

        Returns
        -------
        numpy.ndarray
            (u - u_mean) / u_std.
        """
        return (np.asarray(u, dtype=float) - self.u_mean) / self.u_std

    def w(self, w: np.ndarray) -> np.ndarray:
        """Normalise disturbances per channel.

        Parameters
        ----------
        w : numpy.ndarray
            Disturbances, last axis the 2 channels.

        Returns
        -------
        numpy.ndarray
            (w - w_mean) / w_std.
        """
        return (np.asarray(w, dtype=float) - self.w_mean) / self.w_std

    def y(self, y: np.ndarray | float) -> np.ndarray:
        """Normalise an output (or a reference).

        Parameters
        ----------
        y : numpy.ndarray or float
            Temperature [degC].

        Returns
        -------
        numpy.ndarray
            (y - y_mean) / y_std.
        """
        return (np.asarray(y, dtype=float) - self.y_mean) / self.y_std

    def u_phys(self, un: np.ndarray | float) -> np.ndarray:
        """Undo :meth:`u`.

        Parameters
        ----------
        un : numpy.ndarray or float
            Normalised input.

        Returns
        -------
        numpy.ndarray
            Input [W].
        """
        return np.asarray(un) * self.u_std + self.u_mean

    def y_phys(self, yn: np.ndarray | float) -> np.ndarray:
        """Undo :meth:`y`.

        Parameters
        ----------
        yn : numpy.ndarray or float
            Normalised output.

        Returns
        -------
        numpy.ndarray
            Temperature [degC].
        """
        return np.asarray(yn) * self.y_std + self.y_mean


@dataclass(frozen=True)
class IdentificationData:
    """Logged identification experiment in physical units.

    ``u[t]``, ``w[t]`` (ambient, solar) and ``y[t]`` for t = 0..T-1, plus
    ``y[T]``: the measurement that arrives with the first closed-loop step. The
    extra sample lets the Hankel matrices pair every input u_t with the output
    y_{t+1} it influences (see hankel.py).

    Attributes
    ----------
    u : numpy.ndarray
        Heating power [W], shape (T,).
    w : numpy.ndarray
        Ambient temperature [degC] and solar radiation [W/m2], shape (T, 2).
    y : numpy.ndarray
        Zone temperature [degC], shape (T + 1,).

    Raises
    ------
    IdentificationError
        On construction, if the shapes do not match or a value is not finite.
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
                raise IdentificationError(f"identification signal {name} contains "
                                          "non-finite values")

    @property
    def T(self) -> int:
        return int(self.u.shape[0])

    def normalizer(self) -> Normalizer:
        """The normaliser of this experiment (y without its extra last sample).

        Returns
        -------
        Normalizer
            Means and standard deviations of u, w and y[:T].
        """
        return Normalizer.from_data(self.u, self.w, self.y[:self.T])
