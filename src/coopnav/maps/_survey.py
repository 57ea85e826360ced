"""Reading scattered survey points (longitude, latitude, height, anomaly) from CSV files."""

from __future__ import annotations

import lzma
import zipfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from coopnav.errors import CoopnavError

#: Standard column names of a survey table: degrees, degrees, metres above ground, nT.
SURVEY_COLUMNS = ("longitude", "latitude", "height_m", "anomaly_nt")

#: Accepted names per column, most specific first; matched case-insensitively.
COLUMN_ALIASES: Mapping[str, tuple[str, ...]] = {
    "longitude": ("longitude", "longitude_deg", "lon", "lon_deg", "long", "lng", "x"),
    "latitude": ("latitude", "latitude_deg", "lat", "lat_deg", "y"),
    "height_m": ("height_m", "height", "altitude_m", "altitude", "alt", "elevation_m",
                 "elevation", "z"),
    "anomaly_nt": ("total_field_anomaly_nt", "total_field_anomaly", "anomaly_nt", "anomaly",
                   "tmi_nt", "tmi", "tfa", "mag_nt", "mag", "magnetic", "value"),
}

#: Attribution and licence the BGS survey requires (docs/method.md section 7), and how to
#: recognise it.
BGS_CREDIT = "Contains British Geological Survey materials (c) UKRI 2021"
BGS_LICENSE = "CC-BY 4.0"
BGS_FILE_STEM = "britain-magnetic"



def read_survey(
    path: str | Path,
    *,
    longitude: str | None = None,
    latitude: str | None = None,
    height: str | None = None,
    anomaly: str | None = None,
) -> pd.DataFrame:
    """Read scattered survey points from a CSV file, optionally compressed.

    Parameters
    ----------
    path
        A CSV file; ``.xz``, ``.gz``, ``.bz2``, ``.zip`` and ``.zst`` are decompressed.
    longitude, latitude, height, anomaly
        Names of the columns holding longitude (degrees), latitude (degrees), flight height
        (m) and total-field anomaly (nT). Each left out is found among the usual names
        (:data:`COLUMN_ALIASES`), ignoring case.

    Returns
    -------
    pandas.DataFrame
        Columns :data:`SURVEY_COLUMNS` as float64. ``attrs`` holds ``source`` (the path) and,
        for the BGS survey, the ``credit`` and ``license`` its use requires.

    Raises
    ------
    CoopnavError
        If the file is missing or unreadable, a column is missing, there are no rows, or a
        value is not a finite number.
    """
    path = Path(path)
    if not path.is_file():
        raise CoopnavError(f"{path}: survey file not found")
    try:
        raw = pd.read_csv(path, compression="infer")
    except (ValueError, OSError, EOFError, lzma.LZMAError, zipfile.BadZipFile) as exc:
        raise CoopnavError(f"{path}: cannot read as CSV ({one_line(exc)})") from exc
    given = {"longitude": longitude, "latitude": latitude, "height_m": height,
             "anomaly_nt": anomaly}
    survey = pd.DataFrame({name: _numeric_column(raw, name, given[name], path)
                           for name in SURVEY_COLUMNS})
    if survey.empty:
        raise CoopnavError(f"{path}: the survey has no data rows")
    survey.attrs["source"] = str(path)
    if BGS_FILE_STEM in path.name:
        survey.attrs["credit"] = BGS_CREDIT
        survey.attrs["license"] = BGS_LICENSE
    return survey




def _numeric_column(raw: pd.DataFrame, name: str, given: str | None, path: Path) -> pd.Series:
    column = _find_column(raw, name, given, path)
    values = pd.to_numeric(raw[column], errors="coerce")
    bad = ~np.isfinite(values.to_numpy(dtype=float))
    if bad.any():
        row = int(np.argmax(bad))
        raise CoopnavError(
            f"{path}: column {column!r} has a value that is not a finite number at data row "
            f"{row + 1}: {raw[column].iloc[row]!r}"
        )
    return values.astype(np.float64)


def _find_column(raw: pd.DataFrame, name: str, given: str | None, path: Path) -> str:
    if given is not None:
        if given not in raw.columns:
            raise CoopnavError(f"{path}: no column {given!r} (given for {name}); "
                               f"columns are {', '.join(map(str, raw.columns))}")
        return given
    by_lower = {str(column).strip().lower(): column for column in raw.columns}
    for alias in COLUMN_ALIASES[name]:
        if alias in by_lower:
            return str(by_lower[alias])
    raise CoopnavError(
        f"{path}: no {name} column (looked for {', '.join(COLUMN_ALIASES[name])}); "
        f"columns are {', '.join(map(str, raw.columns))}"
    )


def one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


# -- checks --------------------------------------------------------------------------------
