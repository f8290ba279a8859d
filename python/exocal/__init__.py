"""exocal from Python: subject-specific kinematic calibration of hand exoskeletons.

A thin layer over the Rust library (the `_exocal` extension, PyO3 abi3): nothing is
computed here. DataFrames (pandas, polars) and dicts of arrays are turned into named
float64 columns and handed to the library, which checks them as it checks an exo CSV.

    >>> import exocal
    >>> dev = exocal.Device.load("pipelines/devices/maestro-twin.toml")
    >>> links = exocal.calibrate(dev, "flat.csv", "mcp.csv", hand_length_cm=18.5)
    >>> angles = exocal.track(links, {"time_s": t, "index_alpha2": a2, ...})  # dict of arrays

Errors: ``OSError`` for a file that cannot be read, ``ValueError`` for bad input, each
with the message of the ``exocal`` command line. A calibration whose checks failed
returns its links and warns (``CalibrationWarning``) with the CLI's message.
"""

from __future__ import annotations

import os
import warnings
from typing import Any, Mapping, Optional, Sequence, Union

import numpy as np

from ._exocal import C3dRecording, Device, Links, version
from ._exocal import calibrate_recordings as _calibrate
from ._exocal import read_c3d as _read_c3d
from ._exocal import track_columns as _track
from ._exocal import view_page as _view

__all__ = ["Device", "Links", "C3dRecording", "calibrate", "track", "view", "read_c3d", "CalibrationWarning", "__version__"]
__version__ = version()

class CalibrationWarning(UserWarning):
    """The recordings do not determine the links (``checks_failed``): do not trust them."""


def _columns(data: Any, name: str) -> Union[str, tuple]:
    """A recording as a path (str / PathLike) or as (name, [(column, float64 array), ...])."""
    if isinstance(data, (str, os.PathLike)):
        return os.fspath(data)
    if isinstance(data, Mapping):
        items = list(data.items())
    elif hasattr(data, "columns") and hasattr(data, "__getitem__"):
        # pandas or polars DataFrame: columns in order.
        items = [(str(c), data[c]) for c in data.columns]
    else:
        raise TypeError(
            f"{name}: expected a path, a pandas or polars DataFrame, or a dict of arrays, found {type(data).__name__}"
        )
    cols = []
    for c, v in items:
        if hasattr(v, "to_numpy"):
            v = v.to_numpy()
        a = np.asarray(v)
        if a.ndim != 1:
            raise ValueError(f"{name}: column '{c}': expected one value per sample (1-D), found shape {a.shape}")
        try:
            a = np.ascontiguousarray(a, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{name}: column '{c}': expected numbers, found {a.dtype}") from None
        cols.append((str(c), a))
    return (name, cols)


def calibrate(
    device: Device,
    flat: Any,
    mcp: Any,
    *,
    weights: Union[None, str, os.PathLike, Mapping[str, Any]] = None,
    hand_length_cm: Optional[float] = None,
    pipeline: Union[None, str, os.PathLike] = None,
) -> Links:
    """Calibrate the virtual links of every digit in both recordings (``exocal calibrate``).

    ``flat``/``mcp``: the flat-hand and MCP-flexion recordings of one donning, each a
    path to an exo CSV, a pandas or polars DataFrame, or a dict of 1-D arrays with the
    exo CSV's columns (``time_s``, ``<digit>_<sensor>`` in degrees). ``weights``: a
    weights file or a dict ``{"index": [6 numbers], ...}`` (default: even weights).
    ``pipeline``: a pipeline file whose ``[study.calibration]`` settings to use.
    From paths, ``Links.to_json()`` is byte for byte the CLI's links file.
    """
    if weights is not None and not isinstance(weights, (str, os.PathLike)):
        weights = {str(k): [float(x) for x in v] for k, v in weights.items()}
    links, failed, notice = _calibrate(
        device,
        _columns(flat, "<flat>"),
        _columns(mcp, "<mcp>"),
        weights=os.fspath(weights) if isinstance(weights, os.PathLike) else weights,
        hand_length_cm=hand_length_cm,
        pipeline=os.fspath(pipeline) if pipeline is not None else None,
    )
    if failed is not None:
        warnings.warn(failed, CalibrationWarning, stacklevel=2)
    return links


def track(
    links: Links,
    sensors: Any,
    *,
    digits: Optional[Sequence[str]] = None,
    allow_failed_checks: bool = False,
) -> dict:
    """Joint angles, fingertips, redundant-sensor residuals and closure (``exocal track``).

    ``sensors``: an exo recording as a path, DataFrame or dict of 1-D arrays. Returns a
    dict of float64 arrays with ``exocal track``'s output columns (``time_s``,
    ``<d>_<joint>_deg``, ``<d>_tip_x_mm``, ..., ``<d>_closed`` as 1.0/0.0), computed by
    the same four-lane kernel (the same numbers), in parallel with the GIL released.

    The digits follow ``exocal track``'s policies (docs/formats.md §7.1): every digit of
    the links, each of which the recording must have, and a recorded digit the links lack
    is a ``ValueError`` unless ``digits`` names the digits to track (``--digits``); links
    whose calibration checks failed are a ``ValueError`` unless ``allow_failed_checks``
    (``--allow-failed-checks``; then a ``CalibrationWarning``).
    """
    if isinstance(digits, str):
        digits = [d for d in digits.split(",")]
    names, arrays, _not_closed, notice, failed = _track(
        links,
        _columns(sensors, "<sensors>"),
        digits=list(digits) if digits is not None else None,
        allow_failed_checks=bool(allow_failed_checks),
    )
    for w in failed:
        warnings.warn(w, CalibrationWarning, stacklevel=2)
    if notice:
        warnings.warn(notice, stacklevel=2)
    return dict(zip(names, arrays))


def view(
    links: Links,
    sensors: Any,
    mocap: Any = None,
    path: Union[None, str, os.PathLike] = None,
    *,
    mocap_offset_s: float = 0.0,
    compare: Sequence[str] = ("nominal",),
    display_hz: float = 60.0,
    title: Optional[str] = None,
) -> str:
    """The 3-D replay page of a recording (``exocal view``): one self-contained HTML page.

    ``sensors``: the exo recording (a path, DataFrame or dict of 1-D arrays, as for
    ``track``). ``mocap``: optionally a mocap table of the BUILD form (``time_s``,
    ``<digit>_<joint>_deg``, ``<digit>_tip_x_mm``, ``<digit>_tip_y_mm``; NaN in gaps), on
    the exo clock after adding ``mocap_offset_s``. ``compare``: methods beside the links,
    ``"nominal"`` (the device's nominal links) and/or ``"adaptive"`` (``track --adapt``).
    Writes the page to ``path`` when given; returns its HTML either way.
    """
    if isinstance(compare, str):
        compare = [compare]
    html = _view(
        links,
        _columns(sensors, "<sensors>"),
        mocap=_columns(mocap, "<mocap>") if mocap is not None else None,
        mocap_offset_s=float(mocap_offset_s),
        compare=[str(c) for c in compare],
        display_hz=float(display_hz),
        title=title,
    )
    if path is not None:
        tmp = os.fspath(path) + ".tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(html)
        os.replace(tmp, os.fspath(path))
    return html


def _c3d_to_pandas(self: C3dRecording):
    """Markers as a pandas DataFrame: one row per frame, columns (label, axis) in mm, NaN in gaps."""
    import pandas as pd

    pts = self.points
    cols = pd.MultiIndex.from_tuples([(lab, ax) for lab in self.labels for ax in "xyz"], names=["marker", "axis"])
    df = pd.DataFrame(pts.reshape(pts.shape[0], -1), columns=cols)
    df.index = pd.Index(self.time_s, name="time_s")
    return df


def _c3d_analog_to_pandas(self: C3dRecording):
    """Analog channels as a pandas DataFrame: one row per analog sample, one column per channel."""
    import pandas as pd

    a = self.analog
    df = pd.DataFrame(a.T, columns=list(self.analog_labels))
    rate = self.analog_rate_hz
    df.index = pd.Index(np.arange(a.shape[1]) / rate if rate > 0 else np.arange(a.shape[1]), name="time_s")
    return df


def read_c3d(path: Union[str, os.PathLike]) -> C3dRecording:
    """Read a C3D file: ``labels``, ``point_rate_hz``, ``points`` (frames × markers × 3, mm,
    NaN gaps), ``analog_labels``, ``analog_rate_hz``, ``analog`` (channels × samples),
    ``to_pandas()`` and ``analog_to_pandas()``."""
    return _read_c3d(os.fspath(path))

