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
    elevation_zones; with ``learn_mask=True`` also sky_obstruction and `sky_mask`.

    Parameters
    ----------
    data : dict
        The night document.
    sky_mask : numpy.ndarray, optional
        The learned sky mask (height x width uint8, 255 sky, 0 masked).
    """

    __slots__ = ("_sky_mask",)

    def __init__(self, data, sky_mask=None):
        super().__init__(data)
        object.__setattr__(self, "_sky_mask", sky_mask)

    @property
    def sky_mask(self):
        """The sky mask the night taught (``calibrate_night(..., learn_mask=True)``).

        Returns
        -------
        numpy.ndarray or None
            Height x width uint8: 255 where the frame sees sky, 0 where trees, buildings or the
            ground hide it (night/sky_obstruction.h); `skyreg.solve(..., mask=)` takes it. None
            when not asked for or not learned (``sky_obstruction.message`` says why).
        """
        return self._sky_mask

    def __reduce__(self):
        return (type(self), (self._data, self._sky_mask))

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
                    num_threads=2, learn_mask=False):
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
    learn_mask : bool, optional
        Also learn the camera's sky mask from the night (`skyreg night --learn-mask`: cells
        where stars bright enough elsewhere at that elevation are predicted and never found,
        and those below the horizon; docs/night.md): `NightResult.sky_mask`, and
        sky_mask.png in `out`.

    Returns
    -------
    NightResult
        night.json as a Record.

    Raises
    ------
    InputError
        No frames, frames of different sizes, a frame without a time or site, an unreadable
        image, an option out of range, or an `out` that is a file or holds a file of the
        night's names that is a frame's image (a symbolic or hard link): refused before any
        work.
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
    document, mask = _skyreg.calibrate_night(source, _native_catalog(catalog), attitude,
                                             pointing_tolerance_deg, seeded_pointing_tolerance_deg, seed,
                                             num_threads, "" if out is None else os.fspath(out),
                                             bool(learn_mask))
    sky_mask = None
    if mask is not None:
        data, height, width = mask
        sky_mask = np.frombuffer(data, dtype=np.uint8).reshape(height, width).copy()
    return NightResult(document, sky_mask)


__all__ = ["calibrate_night", "NightResult"]
