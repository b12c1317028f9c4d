# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Measured weather from a TMY3 or EPW file as the plant's disturbances (paper, Sec. III).

The paper's building (eq. buildEq) takes three disturbances: the ambient temperature [degC], one
solar radiation [W/m2] and the internal gains. A weather file gives the first two; the internal
gains keep the office schedule of :func:`deepc_ros.sim.gains.internal_gains`.

Files are read with pvlib's readers (``pvlib.iotools.read_tmy3``, ``pvlib.iotools.read_epw``) and
must hold one typical year: 8760 contiguous hourly rows with finite ``temp_air`` and ``ghi``. A
typical year mixes months of different years, so a start is a month and day, and the year is
taken as cyclic: a run from ``11-01`` past 31 December continues with 1 January of the file.

Mapping and resampling to the 10-minute step (deepc_ros.config.DT_S), with row ``i`` of the
file labelled by the end of its hour, ``t_i = (i + 1) h`` after 1 January 00:00 (TMY3 and EPW both
report the hour *ending* at the stamp; pvlib labels EPW rows by the hour's start, so its stamp
is shifted by one hour here):

* Ambient temperature: the dry-bulb temperature ``temp_air`` is a reading at the stamp, so it is
  interpolated linearly between the hourly stamps (the stamp of 1 January 00:00 is the file's
  last row, 31 December 24:00) and sampled at the start of each 10-minute step.
* Solar radiation: the global horizontal irradiance ``ghi``. The paper's model takes a single
  solar radiation [W/m2] and the irradiance on a horizontal surface is the quantity that does
  not depend on the building's orientation, so GHI is the natural input. A file's GHI is the
  mean over the hour ending at its stamp; each 10-minute step inside that hour gets that mean
  (held, not interpolated), so the solar energy of every hour is kept exactly. The paper notes
  that the model is very sensitive to solar gains, and an interpolation would move energy
  between hours (into the night at sunrise and sunset).
"""
from __future__ import annotations

import datetime as _dt
import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from deepc_ros.config import DT_S, ConfigError, WeatherConfig, parse_weather_start
from deepc_ros.sim.gains import internal_gains

__all__ = [
    "HOURS_PER_YEAR", "HourlyWeather", "read_weather", "start_step", "file_disturbances",
    "file_sha256",
]

HOURS_PER_YEAR: int = 8760  # one typical (non-leap) year of hourly rows
_COERCE_YEAR = 1990  # any non-leap year: the index only has to be monotonic for the step check
_HEADER_LINES = {"tmy3": 2, "epw": 8}  # lines above the first data row (for error messages)


@dataclass(frozen=True)
class HourlyWeather:
    """One typical year of hourly weather, as read from a file.

    Attributes
    ----------
    path : str
        The file.
    kind : str
        ``tmy3`` or ``epw``.
    temp_air : numpy.ndarray
        Dry-bulb temperature at the end of each hour [degC], shape (8760,).
    ghi : numpy.ndarray
        Global horizontal irradiance, mean over each hour [W/m2], shape (8760,).
    site : str
        The station's name from the file's header.
    """

    path: str
    kind: str
    temp_air: np.ndarray
    ghi: np.ndarray
    site: str


def _kind(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".epw":
        return "epw"
    if suffix == ".csv":
        return "tmy3"
    raise ConfigError(f"weather file {str(path)!r}: unknown format {suffix or '(no suffix)'!r}; "
                      "expected a TMY3 file (.csv) or an EPW file (.epw)")


def _row(kind: str, i: int) -> str:
    return f"data row {i + 1} (line {i + 1 + _HEADER_LINES[kind]})"


@functools.lru_cache(maxsize=8)
def _read_cached(path: str, mtime_ns: int) -> HourlyWeather:
    import pvlib  # imported here: only a run with a weather file needs pandas and pvlib

    p = Path(path)
    kind = _kind(p)
    try:
        if kind == "tmy3":
            data, meta = pvlib.iotools.read_tmy3(path, coerce_year=_COERCE_YEAR, map_variables=True)
            stamps = data.index  # hour ending
            site = str(meta.get("Name", "")).strip('"')
        else:
            data, meta = pvlib.iotools.read_epw(path, coerce_year=_COERCE_YEAR)
            # pvlib labels EPW rows by the hour's start
            stamps = data.index + np.timedelta64(1, "h")
            site = str(meta.get("city", ""))
    except ConfigError:
        raise
    except Exception as exc:  # pvlib/pandas parse errors: name the file, keep the reason
        raise ConfigError(f"weather file {path!r}: cannot be read as {kind.upper()} "
                          f"({type(exc).__name__}: {exc})") from exc
    missing = [c for c in ("temp_air", "ghi") if c not in data.columns]
    if missing:
        raise ConfigError(f"weather file {path!r}: missing column(s) {', '.join(missing)} "
                          "(dry-bulb temperature and GHI); found "
                          f"{', '.join(map(str, data.columns[:12]))} ...")
    n = len(data)
    if n < 2:
        raise ConfigError(f"weather file {path!r}: {n} data rows; expected "
                          f"{HOURS_PER_YEAR} hourly rows")
    step_h = np.diff(stamps.as_unit("s").asi8) / 3600.0
    # pvlib moves the last row into the next year (for 31 December 24:00): in a file that does
    # not end there, only the length is wrong, so that is checked before the last step
    bad = np.flatnonzero(step_h[:-1] != 1.0)
    if not bad.size and n != HOURS_PER_YEAR:
        raise ConfigError(f"weather file {path!r}: {n} hourly rows; expected one typical year of "
                          f"{HOURS_PER_YEAR}")
    bad = np.flatnonzero(step_h != 1.0)
    if bad.size:
        i = int(bad[0]) + 1
        raise ConfigError(f"weather file {path!r}: {_row(kind, i)} is {step_h[i - 1]:g} h after "
                          "the row before; expected contiguous hourly rows (a gap or a "
                          "wrong time step)")
    if n != HOURS_PER_YEAR:
        raise ConfigError(f"weather file {path!r}: {n} hourly rows; expected one typical year of "
                          f"{HOURS_PER_YEAR}")
    out = {}
    for col in ("temp_air", "ghi"):
        v = np.asarray(data[col].to_numpy(dtype=float, na_value=np.nan), float)
        nonfinite = np.flatnonzero(~np.isfinite(v))
        if nonfinite.size:
            i = int(nonfinite[0])
            raise ConfigError(f"weather file {path!r}: {_row(kind, i)}: {col} = {float(v[i])!r}; "
                              "expected a finite number")
        out[col] = v
    neg = np.flatnonzero(out["ghi"] < 0)
    if neg.size:
        i = int(neg[0])
        raise ConfigError(f"weather file {path!r}: {_row(kind, i)}: ghi = "
                          f"{float(out['ghi'][i])!r}; expected >= 0 W/m2")
    out["temp_air"].setflags(write=False)
    out["ghi"].setflags(write=False)
    return HourlyWeather(path=path, kind=kind, temp_air=out["temp_air"], ghi=out["ghi"], site=site)


def read_weather(path: str | Path) -> HourlyWeather:
    """Read and check a TMY3 (.csv) or EPW (.epw) file; cached per file and modification time.

    Parameters
    ----------
    path : str or Path
        The weather file.

    Returns
    -------
    HourlyWeather
        Its hourly dry-bulb temperature and GHI.

    Raises
    ------
    ConfigError
        Naming the file (and the row) for a missing file, an unknown format, missing columns,
        a gap or a time step other than 1 h, a length other than 8760 rows, or a non-finite or
        negative value.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"weather file {str(p)!r} does not exist: expected a TMY3 (.csv) or "
                          "EPW (.epw) file")
    return _read_cached(str(p), p.stat().st_mtime_ns)


def start_step(start: str, dt_s: float = DT_S) -> int:
    """Steps from 1 January 00:00 to 00:00 of the start day ``start`` ("MM-DD" or "YYYY-MM-DD").

    Parameters
    ----------
    start : str
        Month and day; a year, if given, is ignored (typical years mix years).
    dt_s : float, optional
        Step length [s].

    Returns
    -------
    int
        The step of the typical (non-leap) year at which the run starts.

    Raises
    ------
    ConfigError
        For a date that is not "MM-DD" or "YYYY-MM-DD", or 29 February.
    """
    month, day = parse_weather_start(start)
    doy = (_dt.date(2001, month, day) - _dt.date(2001, 1, 1)).days
    return int(round(doy * 86400.0 / dt_s))


def file_disturbances(path: str | Path, start: str, n: int, weather: WeatherConfig,
                      with_gains: bool = True, dt_s: float = DT_S) -> np.ndarray:
    """(n, 3) disturbances from a weather file, step 0 = 00:00 of ``start``.

    Ambient and solar come from the file as the module docstring states; the internal gains
    keep the office schedule of ``weather`` (deepc_ros.sim.gains.internal_gains), with step 0
    counted as a Monday as in the generated profiles.

    Parameters
    ----------
    path : str or Path
        TMY3 or EPW file.
    start : str
        Start day, "MM-DD" or "YYYY-MM-DD".
    n : int
        Number of steps.
    weather : WeatherConfig
        Only its internal-gains schedule is used.
    with_gains : bool, optional
        Include the internal gains (False: zero, the ``without_gains`` scenario).
    dt_s : float, optional
        Step length [s]; must divide an hour.

    Returns
    -------
    numpy.ndarray
        w of eq. buildEq, shape (n, 3): ambient [degC], solar (GHI) [W/m2], internal gains.

    Raises
    ------
    ConfigError
        For a bad file (:func:`read_weather`), a bad start (:func:`start_step`) or a step
        that does not divide an hour.
    """
    if 3600.0 % dt_s:
        raise ConfigError(f"dt_s={dt_s}: expected a step that divides an hour")
    hw = read_weather(path)
    per_hour = int(round(3600.0 / dt_s))
    s = (start_step(start, dt_s) + np.arange(int(n))) % (HOURS_PER_YEAR * per_hour)
    t_h = s / per_hour  # hours since 1 January 00:00 at the start of each step
    # temperature stamps 0, 1, ..., 8760 h; the stamp at 0 h is the last row (31 December 24:00)
    stamps_temp = np.concatenate([hw.temp_air[-1:], hw.temp_air])
    ambient = np.interp(t_h, np.arange(HOURS_PER_YEAR + 1, dtype=float), stamps_temp)
    solar = hw.ghi[s // per_hour]  # the hour ending at stamp floor(t) + 1 is row floor(t)
    gains = internal_gains(int(n), weather, with_gains, dt_s)
    return np.column_stack([ambient, solar, gains])


def file_sha256(path: str | Path) -> str:
    """The sha256 of a file's bytes, lowercase hex: names a weather file's content in a bag.

    Parameters
    ----------
    path : str or Path
        The file.

    Returns
    -------
    str
        64 hex digits.

    Raises
    ------
    ConfigError
        If the file does not exist.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"weather file {str(p)!r} does not exist: expected a TMY3 (.csv) or "
                          "EPW (.epw) file")
    with p.open("rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()
