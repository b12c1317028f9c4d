# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Block-Hankel matrices (paper eq. Hu, Hy, extH) and the index alignment of their blocks.

Index alignment. The controller acts at step k knowing the measurement y_k, the
applied inputs up to u_{k-1} and the disturbances (measured, then forecast) up
to w_{k+Tf-1}. Every input u_t is paired with the output it first moves,
z_t := y_{t+1}. One Hankel column j is then the window of times t = j..j+L-1,
L = Tini + Tf, split at Tini:

    past   (p):  u_t, w_t, z_t = y_{t+1}    for t = k-Tini .. k-1
    future (f):  u_t, w_t, z_t = y_{t+1}    for t = k .. k+Tf-1

so at step k the known part is u_ini = u_{k-Tini..k-1}, w_ini = w_{k-Tini..k-1},
y_ini = y_{k-Tini+1..k} (ending with the latest measurement) and w_f =
w_{k..k+Tf-1}; the decision is u = u_{k..k+Tf-1} and the prediction is
y = y_{k+1..k+Tf}. Vector signals are stacked time-major (all channels of t,
then all of t+1), as in eq. Hu.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

__all__ = [
    "hankel", "DataBlocks", "known_vector", "known_length",
]


def hankel(x: np.ndarray, depth: int) -> np.ndarray:
    """Block-Hankel matrix H_depth[x] of eq. Hu.

    Parameters
    ----------
    x : numpy.ndarray
        Signal of shape (T,) or (T, m), time along the first axis.
    depth : int
        Number of block rows (1 <= depth <= T).

    Returns
    -------
    numpy.ndarray
        (depth * m) x (T - depth + 1) matrix; column j stacks x_j .. x_{j+depth-1} time-major.

    Raises
    ------
    ValueError
        If ``depth`` is outside 1..T.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    T, m = x.shape
    cols = T - depth + 1
    if depth < 1 or cols < 1:
        raise ValueError(f"Hankel depth {depth} needs 1 <= depth <= T={T} samples")
    # Row block i holds x_{i}, x_{i+1}, ..., x_{i+cols-1}.
    idx = np.arange(depth)[:, None] + np.arange(cols)[None, :]
    return x[idx].transpose(0, 2, 1).reshape(depth * m, cols)


@dataclass(frozen=True)
class DataBlocks:
    """The split Hankel blocks of eq. extH, in normalised units.

    Built from normalised u (T,), w (T, nw) and z (T,), z_t = y_{t+1}; or, for a
    multi-input multi-output system (a building's zones controlled together), u (T, nu) and
    z (T, ny), every block time-major as in eq. Hu. The window lengths are not stored beside the
    blocks: :attr:`tini` and :attr:`tf` are the block rows of the input (the config's
    ``tini``/``tf`` that :meth:`from_signals` was given), so they cannot disagree with the
    matrices. Measured inputs beyond ambient and solar (a neighbour zone's temperature) are more
    channels of w.

    Attributes
    ----------
    Up, Wp, Yp : numpy.ndarray
        Past blocks of input, disturbance and output (Tini block rows each).
    Uf, Wf, Yf : numpy.ndarray
        Future blocks of input, disturbance and output (Tf block rows each).
    nu, ny : int
        Channels of the input and of the output (1 and 1 for one zone).
    """

    Up: np.ndarray
    Wp: np.ndarray
    Yp: np.ndarray
    Uf: np.ndarray
    Wf: np.ndarray
    Yf: np.ndarray
    nu: int = 1
    ny: int = 1

    @classmethod
    def from_signals(cls, u: np.ndarray, w: np.ndarray, z: np.ndarray, tini: int,
                     tf: int) -> "DataBlocks":
        """Hankel matrices of depth tini + tf of the signals, split at tini (eq. extH).

        Parameters
        ----------
        u : numpy.ndarray
            Normalised input, shape (T,) or (T, nu).
        w : numpy.ndarray
            Normalised disturbances, shape (T,) or (T, nw).
        z : numpy.ndarray
            Normalised shifted output z_t = y_{t+1}, shape (T,) or (T, ny).
        tini, tf : int
            Past and future window lengths.

        Returns
        -------
        DataBlocks
            The six blocks.

        Raises
        ------
        ValueError
            If u or z is neither a signal (T,) nor a channel matrix (T, m).
        """
        if np.ndim(u) not in (1, 2) or np.ndim(z) not in (1, 2):
            raise ValueError(f"u of shape {np.shape(u)}, z of shape {np.shape(z)}: expected "
                             "shape (T,) or (T, channels)")
        L = tini + tf
        nw = 1 if np.ndim(w) == 1 else np.shape(w)[1]
        nu = 1 if np.ndim(u) == 1 else np.shape(u)[1]
        ny = 1 if np.ndim(z) == 1 else np.shape(z)[1]
        Hu, Hw, Hz = hankel(u, L), hankel(w, L), hankel(z, L)
        if nu == 1 and ny == 1:
            return cls(Hu[:tini], Hw[:tini * nw], Hz[:tini], Hu[tini:], Hw[tini * nw:],
                       Hz[tini:])
        return cls(Hu[:tini * nu], Hw[:tini * nw], Hz[:tini * ny], Hu[tini * nu:],
                   Hw[tini * nw:], Hz[tini * ny:], nu, ny)

    @property
    def tini(self) -> int:
        """Past window length Tini: the block rows of Up."""
        return int(self.Up.shape[0] // self.nu)

    @property
    def tf(self) -> int:
        """Future window length Tf: the block rows of Uf."""
        return int(self.Uf.shape[0] // self.nu)

    @property
    def columns(self) -> int:
        return int(self.Up.shape[1])

    @property
    def nw(self) -> int:
        return int(self.Wp.shape[0] // self.tini)

    @property
    def known(self) -> np.ndarray:
        """Rows multiplying the known vector p = [u_ini; w_ini; y_ini; w_f]."""
        return np.vstack([self.Up, self.Wp, self.Yp, self.Wf])

    @property
    def hhat(self) -> np.ndarray:
        """H-hat = [Up; Wp; Yp; Uf; Wf] (first five blocks of eq. extH)."""
        return np.vstack([self.Up, self.Wp, self.Yp, self.Uf, self.Wf])

    def digest(self) -> str:
        """SHA-256 of the six blocks (shapes and float64 bytes).

        Equal iff the blocks are bitwise equal, so a node can log it and a test can compare
        controllers across processes.

        Returns
        -------
        str
            Hexadecimal digest.
        """
        h = hashlib.sha256()
        for block in (self.Up, self.Wp, self.Yp, self.Uf, self.Wf, self.Yf):
            a = np.ascontiguousarray(block, dtype=np.float64)
            h.update(repr(a.shape).encode())
            h.update(a.tobytes())
        return h.hexdigest()


def known_vector(u_ini: np.ndarray, w_ini: np.ndarray, y_ini: np.ndarray,
                 w_f: np.ndarray) -> np.ndarray:
    """The known vector p = [u_ini; w_ini; y_ini; w_f] of one step (all normalised).

    Parameters
    ----------
    u_ini : numpy.ndarray
        Past inputs u_{k-Tini..k-1}, shape (Tini,).
    w_ini : numpy.ndarray
        Past disturbances w_{k-Tini..k-1}, shape (Tini, nw); flattened time-major.
    y_ini : numpy.ndarray
        Past outputs y_{k-Tini+1..k}, shape (Tini,).
    w_f : numpy.ndarray
        Disturbance forecast w_{k..k+Tf-1}, shape (Tf, nw); flattened time-major.

    Returns
    -------
    numpy.ndarray
        p, of length ``known_length(Tini, Tf, nw)``.
    """
    return np.concatenate([np.ravel(u_ini), np.ravel(w_ini), np.ravel(y_ini), np.ravel(w_f)])


def known_length(tini: int, tf: int, nw: int = 2, nu: int = 1, ny: int = 1) -> int:
    """Length of the known vector p of :func:`known_vector`.

    Parameters
    ----------
    tini, tf : int
        Past and future window lengths.
    nw : int, optional
        Number of disturbance channels (ambient temperature and solar radiation by default).
    nu, ny : int, optional
        Number of input and output channels.

    Returns
    -------
    int
        tini * (nu + nw + ny) + tf * nw.
    """
    return tini * (nu + nw + ny) + tf * nw
