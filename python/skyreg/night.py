"""A night of frames of one fixed camera: one camera model (night/night.h, docs/night.md)."""

import os

import numpy as np

from . import _skyreg
from ._results import Record
from .catalog import native as _native_catalog


class NightResult(Record):
    """night.json (docs/night.md) as attributes (made by `calibrate_night`): attitude, summary,
    camera (the one model: intrinsics, estimates with sigmas, solved_params), frames (each
    frame's solve and joint residuals, its cam_from_enu), attitudes, radial_zones and
    elevation_zones.

    Parameters
    ----------
    data : dict
        The night document.
    """

    __slots__ = ()

    def __repr__(self):
        summary = self._data.get("summary", {})
        return f"<skyreg.NightResult {summary.get('brief', summary)}>"


def _frame(item):
    if isinstance(item, dict):
        if "image" not in item:
            raise _skyreg.InputError("calibrate_night: a frame dict needs an \"image\" (a path or an array)")
        frame = dict(item)
    else:
        frame = {"image": item}
    if isinstance(frame["image"], (str, os.PathLike)):
        frame["image"] = os.fspath(frame["image"])
    elif not isinstance(frame["image"], np.ndarray):
        raise _skyreg.InputError("calibrate_night: a frame's image must be a path or a numpy array, got "
                                 + type(frame["image"]).__name__)
    return frame


def calibrate_night(frames, attitude="tied", catalog=None, hints=None, out=None,
                    pointing_tolerance_deg=1.0, seeded_pointing_tolerance_deg=1.0, seed=True,
                    num_threads=2):
    """One camera model from a night of frames of a fixed camera: every frame solved (the first
    solved one seeds the rest), one joint fit of the intrinsics with one attitude for the night
    ("tied") or one per frame ("free"), residuals per frame and zone by zone.

    Parameters
    ----------
    frames : str, os.PathLike, dict or list
        A rig file or rig dict of one camera over several exposures (docs/rig-file.md), or a
        list of frames: each an image path, a numpy array, or a dict {"image": path or array,
        "hints": dict, "name": str} (hints as skyreg.solve's; site and time required for
        arrays, a FITS path's header gives what the hints do not).
    attitude : str, optional
        "tied" (one cam_from_enu for the night) or "free" (one per frame).
    catalog : Catalog, str or os.PathLike, optional
        The reference catalogue (default: the shared `default_catalog`).
    hints : dict, optional
        Hints for every frame of a list (a frame's own "hints" win key by key).
    out : str or os.PathLike, optional
        Also write night.json, registration.json, the solves and a WCS per frame there.
    pointing_tolerance_deg : float, optional
        Pointing tolerance of the frames solved from their own hints.
    seeded_pointing_tolerance_deg : float, optional
        Pointing tolerance of the frames seeded by the first solved one.
    seed : bool, optional
        Seed the later frames from the first solution.
    num_threads : int, optional
        Threads of the solves.

    Returns
    -------
    NightResult
        night.json as a Record.

    Raises
    ------
    InputError
        No frames, frames of different sizes, a frame without a time or site, an unreadable
        image, or an option out of range.
    """
    if isinstance(frames, (str, os.PathLike)):
        source = os.fspath(frames)
    elif isinstance(frames, dict):
        source = frames
    else:
        source = []
        for item in frames:
            frame = _frame(item)
            if hints:
                frame["hints"] = {**dict(hints), **dict(frame.get("hints") or {})}
            source.append(frame)
    document = _skyreg.calibrate_night(source, _native_catalog(catalog), attitude,
                                       pointing_tolerance_deg, seeded_pointing_tolerance_deg, seed,
                                       num_threads, "" if out is None else os.fspath(out))
    return NightResult(document)


__all__ = ["calibrate_night", "NightResult"]
