"""Solving one image (solve/solve.h), registering a rig (register/register.h) and stacking it
(register/stack_rig.h)."""

import os

import numpy as np

from . import _skyreg
from ._results import Record
from .catalog import native as _native_catalog
from .detection import detection_options

# The one options table (solve/solve_options_table.h), from the binding: the keywords, their
# defaults, ranges and docs below are generated from it, as are the CLI flags and JSON keys.
SOLVE_OPTION_TABLE = tuple(_skyreg.solve_option_table())
_SOLVE_FIELDS = tuple(row["name"] for row in SOLVE_OPTION_TABLE)


def solve_options(detection=None, blind=False, **kwargs):
    options = _skyreg.SolveOptions()
    det = dict(detection or {})
    for shortcut in ("threshold_sigma", "num_threads"):
        if shortcut in kwargs:
            det[shortcut] = kwargs.pop(shortcut)
    options.detection = detection_options(**det)
    if blind:
        options.mode = "blind"
    for name, value in kwargs.items():
        if name not in _SOLVE_FIELDS:
            raise TypeError(f"solve: unknown option {name!r}; known: {', '.join(_SOLVE_FIELDS)}, "
                            "detection, blind, threshold_sigma, num_threads")
        setattr(options, name, value)  # the table's strict check (InputError naming the option)
    options.check()
    return options


def _options_doc():
    lines = ["Solve options (solve/solve.h), every keyword checked as `skyreg solve` checks its flag.",
             "",
             "Parameters", "----------",
             "detection : dict, optional",
             "    detect() options (detect/detect.h DetectionOptions).",
             "blind : bool, optional",
             "    True is mode=\"blind\".",
             "threshold_sigma, num_threads : optional",
             "    Shortcuts passed to detection."]
    for row in SOLVE_OPTION_TABLE:  # the options table (SOLVE_OPTION_TABLE)
        lines += [f"{row['name']} : optional", f"    {row['help']} ({row['cli_flag']})"]
    lines += ["", "Returns", "-------", "skyreg._skyreg.SolveOptions", "    The checked options.",
              "", "Raises", "------", "TypeError", "    On an unknown option name.",
              "InputError", "    On a value of the wrong kind or out of range (naming the option)."]
    return "\n".join(lines)


def _options_signature():
    import inspect
    kw = inspect.Parameter.KEYWORD_ONLY
    params = [inspect.Parameter("detection", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=None),
              inspect.Parameter("blind", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=False)]
    params += [inspect.Parameter(row["name"], kw, default=row["default"]) for row in SOLVE_OPTION_TABLE]
    params += [inspect.Parameter(name, kw, default=None) for name in ("threshold_sigma", "num_threads")]
    return inspect.Signature(params)


solve_options.__doc__ = _options_doc()
solve_options.__signature__ = _options_signature()


class SolveResult(Record):
    """The solution of one image: the JSON document of `skyreg solve --json` (docs/solve.md)
    as attributes (made by `solve`), plus

    - ``solved`` (bool) and ``reason``;
    - ``attitude`` (ra_deg, dec_deg, az_deg, el_deg, roll_deg, cam_from_enu, cam_from_icrs);
    - ``camera`` (fx_px, fy_px, cx_px, cy_px, k1..p2, focal_mm) and ``calibration.estimates``
      (each with value and sigma);
    - ``stars``: the identified stars as numpy arrays (measured_u_px, measured_v_px,
      predicted_u_px, predicted_v_px, residual_px, mag, outlier, ...; id and name lists);
    - ``timings`` (detect_ms, ..., total_ms);
    - ``catalog``: the catalogue used (path, stars in the field; ``deeper_than`` when a deeper
      one was taken for a narrow field: `solve`'s deep_catalog);
    - ``field``: the image centre's ra/dec, width/height (deg), pixscale_arcsec,
      orientation_deg and parity through the WCS (None without one);
    - ``wcs_header()``: the TAN-SIP WCS as an astropy.io.fits.Header (astropy.wcs.WCS reads
      it), ``wcs_cards()`` the same as 80-character FITS cards.

    Parameters
    ----------
    document : dict
        The solve document.
    wcs_cards : list of str
        The TAN-SIP WCS as FITS cards (empty when there is none).
    stars : dict
        The identified stars as numpy columns.
    field : dict, optional
        The field (image centre, size, scale, orientation, parity), None without a WCS.
    """

    __slots__ = ()

    def __init__(self, document, wcs_cards, stars, field=None):
        super().__init__(document)
        self._data["_field"] = field
        self._data["_wcs_cards"] = list(wcs_cards)
        self._data["_stars"] = stars
        self._data["_stars_record"] = Record(stars)  # built once: the same arrays every access
        for column in stars.values():
            if hasattr(column, "flags"):
                column.flags.writeable = False  # shared views: results are read-only

    @property
    def stars(self):
        """The identified stars (built once, read-only numpy columns).

        Returns
        -------
        Record
            measured_u_px, measured_v_px, predicted_u_px, predicted_v_px, residual_px, mag,
            outlier, ... arrays; id and name lists.
        """
        return self._data["_stars_record"]

    def __reduce__(self):
        return (SolveResult, (self.document, self._data["_wcs_cards"], self._data["_stars"],
                              self._data["_field"]))

    @property
    def field(self):
        """The field through the solve's WCS (None without one; docs/python.md "Field"):
        ra_center_deg, dec_center_deg (ICRS at the image centre pixel), width_deg, height_deg
        (across the pixel edges through the centre), pixscale_arcsec (at the centre),
        orientation_deg (position angle of +v, north through east), parity (the sign of det(CD):
        +1 as a camera sees the sky, -1 mirrored, as camera.parity).

        Returns
        -------
        Record or None
            The field, None when the image was not solved or the solve made no WCS.
        """
        field = self._data["_field"]
        return None if field is None else Record(field)

    @property
    def document(self):
        """The JSON document.

        Returns
        -------
        dict
            The document as `skyreg solve --json` writes it.
        """
        return {k: v for k, v in self._data.items() if not k.startswith("_")}

    def wcs_cards(self):
        """The solve's TAN-SIP WCS as FITS cards.

        Returns
        -------
        list of str
            80-character FITS header cards (as the ``--wcs`` file holds).

        Raises
        ------
        InputError
            When the image was not solved or the solve was run with ``wcs=False``.
        """
        if not self._data["_wcs_cards"]:
            raise _skyreg.InputError(f"{self._data.get('image')}: no WCS: "
                                     + ("the image was not solved: " + self._data.get("reason", "")
                                        if not self._data.get("solved") else "not requested (wcs=False)"))
        return list(self._data["_wcs_cards"])

    def wcs_header(self):
        """The solve's TAN-SIP WCS as an astropy header.

        Returns
        -------
        astropy.io.fits.Header
            The cards of `wcs_cards` (``astropy.wcs.WCS`` reads it).

        Raises
        ------
        InputError
            When there is no WCS (see `wcs_cards`).
        """
        from astropy.io import fits
        return fits.Header.fromstring("".join(card.ljust(80) for card in self.wcs_cards()))

    def __repr__(self):
        return f"<skyreg.SolveResult {self._data.get('summary', '')}>"


def _hints_dict(hints):
    if hints is None:
        return {}
    if not isinstance(hints, dict):
        raise TypeError(f"hints: expected a dict, got {type(hints).__name__}")
    return hints


def installed_deeper_catalogs():
    """The deeper catalogues installed on this machine, deepest first: Debian's
    astrometry-data-tycho2 index files (/usr/share/astrometry), then Stellarium's stars
    (docs/catalog.md). What `solve` takes for a narrow field when no catalogue is given.

    Returns
    -------
    list of str
        Their paths, deepest first; empty when none is installed.
    """
    return _skyreg.installed_deeper_catalogs()


def _deeper_catalogs(deep_catalog, catalog):
    """The deeper catalogues of a narrow field for `deep_catalog` (as `skyreg solve
    --deep-catalog`): None = those installed when no `catalog` is given, else none; False or
    "none" = none; a path; or a list of paths, tried in order."""
    if deep_catalog is None:
        return _skyreg.installed_deeper_catalogs() if catalog is None else []
    if deep_catalog is False or (isinstance(deep_catalog, str) and deep_catalog == "none"):
        return []
    if isinstance(deep_catalog, (str, os.PathLike)):
        return [os.fspath(deep_catalog)]
    if isinstance(deep_catalog, (list, tuple)):
        for p in deep_catalog:
            if not isinstance(p, (str, os.PathLike)):
                raise TypeError(f"deep_catalog: expected paths, got {type(p).__name__} in the list")
        return [os.fspath(p) for p in deep_catalog]
    raise TypeError(f"deep_catalog: expected None, False, 'none', a path or a list of paths, "
                    f"got {type(deep_catalog).__name__}")


def solve(image, hints=None, blind=False, catalog=None, hdu=0, wcs=True, deep_catalog=None, mask=None,
          **options):
    """Solves one image.

    Parameters
    ----------
    image : numpy.ndarray, str or os.PathLike
        A numpy array of any image dtype, or a path (FITS, TIFF, PNG, JPEG, camera raw).
    hints : dict, optional
        site=(lon_deg, lat_deg, height_m), time="2016-12-07T15:09:29Z",
        pointing_azel=(az, el, roll) or pointing_radec=(ra, dec, roll) (degrees),
        focal_mm, pixel_um, pressure_hpa, temperature_c, humidity (0..1), wavelength_um,
        dut1_s. For a FITS path, hints missing here are read from its header (DATE-OBS,
        SITELAT, OBJCTAZ, ...), as `skyreg solve` does.
    blind : bool, optional
        Solve blind (mode="blind": no pointing or lens hint used for identification).
    catalog : Catalog, str or os.PathLike, optional
        The reference catalogue (default: the shared `default_catalog`).
    hdu : int, optional
        The FITS HDU to read.
    wcs : bool, optional
        Fit the TAN-SIP WCS (default True; `SolveResult.field` needs it).
    deep_catalog : str, os.PathLike, list, False or None, optional
        A deeper catalogue for narrow fields, as `skyreg solve --deep-catalog`: used instead
        when a hinted frame holds fewer than 25 stars of the catalogue, and tried by a blind
        solve that finds nothing (docs/catalog.md). None (default): the installed ones
        (`installed_deeper_catalogs()`: Debian's astrometry-data-tycho2 index files, then
        Stellarium's stars) when no `catalog` is given, else none; False or "none": never.
        `SolveResult.catalog` says which was used.
    mask : numpy.ndarray, str or os.PathLike, optional
        A sky mask, as `skyreg solve --mask`: an image of the frame's size (a path or an array),
        white where the frame sees sky, black where trees, buildings or the ground hide it
        (below half its maximum = masked). Masked pixels are never detected nor fitted; the
        document's "sky_mask" says how many were masked. None (default): all sky.
    **options
        `solve_options` keywords: every row of SOLVE_OPTION_TABLE (the options of
        `skyreg solve`, under their JSON names: pointing_tolerance_deg, focal_tolerance,
        parity, reference_density_factor, ...), detection=dict(...), threshold_sigma,
        num_threads.

    Returns
    -------
    SolveResult
        "Not solved" is a result with solved False and a reason, not an exception.

    Raises
    ------
    InputError
        When the image cannot be read, a hint or an option is bad (naming it).
    TypeError
        On an unknown option name or hints that are not a dict.
    """
    deeper = _deeper_catalogs(deep_catalog, catalog)
    out = _skyreg.solve(image, _hints_dict(hints), solve_options(**options), bool(blind), hdu,
                        _native_catalog(catalog), bool(wcs), deeper, mask)
    return SolveResult(out["document"], out["wcs_cards"], out["stars"], out["field"])


def solve_centroids(centroids, size, flux=None, hints=None, blind=False, catalog=None, wcs=True,
                    deep_catalog=None, **options):
    """Solves a star list given as centroids, as tetra3 and cedar-solve users do.

    Parameters
    ----------
    centroids : array_like, shape (N, 2)
        Star centroids (u, v) in skyreg's pixels (docs/conventions.md: the centre of the first
        pixel is (0, 0), u to the right, v down), brightest first unless `flux` is given.
        tetra3's (y, x) centroids are ``centroids[:, ::-1]``; a 1-based FITS table's X, Y less 1.
    size : tuple of int
        The image's (width, height) in pixels (tetra3's ``size`` is (height, width)).
    flux : array_like, shape (N,), optional
        A brightness per star (larger = brighter); the stars are ordered by it.
    hints : dict, optional
        As for `solve` (site, time, pointing, focal_mm, pixel_um, ...). Without a pointing and a
        lens the solve is blind.
    blind : bool, optional
        Solve blind (no pointing or lens hint used for identification).
    catalog : Catalog, str or os.PathLike, optional
        The reference catalogue (default: the shared `default_catalog`).
    wcs : bool, optional
        Fit the TAN-SIP WCS (default True; `SolveResult.field` needs it).
    deep_catalog : str, os.PathLike, list, False or None, optional
        A deeper catalogue for narrow fields, as for `solve`.
    **options
        `solve_options` keywords, as for `solve`.

    Returns
    -------
    SolveResult
        "Not solved" is a result with solved False and a reason, not an exception.

    Raises
    ------
    InputError
        When a centroid is not finite or outside the image, the shapes do not match, or a hint
        or an option is bad (naming it).
    TypeError
        On an unknown option name or hints that are not a dict.
    """
    c = np.asarray(centroids, dtype=float)
    if c.ndim != 2 or c.shape[1] != 2:
        raise _skyreg.InputError(f"centroids: expected an array of shape (N, 2) of (u, v) pixels, got shape {c.shape}")
    try:
        width, height = (int(x) for x in size)
    except (TypeError, ValueError):
        raise _skyreg.InputError(f"size: expected (width, height) in pixels, got {size!r}") from None
    f = [] if flux is None else np.asarray(flux, dtype=float).ravel().tolist()
    deeper = _deeper_catalogs(deep_catalog, catalog)
    out = _skyreg.solve_centroids(c[:, 0].tolist(), c[:, 1].tolist(), f, width, height, _hints_dict(hints),
                                  solve_options(**options), bool(blind), _native_catalog(catalog), bool(wcs),
                                  deeper)
    return SolveResult(out["document"], out["wcs_cards"], out["stars"], out["field"])


class RegistrationResult(Record):
    """registration.json (docs/register.md) as attributes (made by `register`): views,
    cameras, exposures, pairs (relative rotations, homographies, inter-camera residuals),
    summary.

    Parameters
    ----------
    data : dict
        The registration document.
    """

    __slots__ = ()

    def __repr__(self):
        summary = self._data.get("summary", {})
        return f"<skyreg.RegistrationResult {summary.get('report', summary)}>"


def register(rig, catalog=None, pointing_tolerance_deg=1.0, seeded_pointing_tolerance_deg=0.5,
             seed=True, joint=True, reference_camera="", num_threads=2):
    """Registers every camera of a rig: seeded solves, one joint fit, pair rotations, mappings
    and inter-camera errors.

    Parameters
    ----------
    rig : str, os.PathLike or dict
        A rig file or a rig dict (docs/rig-file.md).
    catalog : Catalog, str or os.PathLike, optional
        The reference catalogue (default: the shared `default_catalog`).
    pointing_tolerance_deg : float, optional
        Pointing tolerance of the first, unseeded solves.
    seeded_pointing_tolerance_deg : float, optional
        Pointing tolerance of the solves seeded from another camera.
    seed : bool, optional
        Seed solves from cameras already solved.
    joint : bool, optional
        Run the joint fit of all cameras and exposures.
    reference_camera : str, optional
        The camera whose frame the others are given in ("": the first).
    num_threads : int, optional
        Threads of the solves.

    Returns
    -------
    RegistrationResult
        registration.json as a Record.

    Raises
    ------
    InputError
        When the rig or an image cannot be read, or an option is out of range.
    """
    if isinstance(rig, (str, os.PathLike)):
        rig = os.fspath(rig)
    document = _skyreg.register(rig, _native_catalog(catalog), pointing_tolerance_deg,
                                seeded_pointing_tolerance_deg, seed, joint, reference_camera,
                                num_threads)
    return RegistrationResult(document)


def stack(rig, out, registration=None, reference_camera="", exposure="", method="mean",
          resample="lanczos3", clip_sigma=3.0, subtract_background=True, catalog=None,
          num_threads=2):
    """Stacks a rig as `skyreg stack` does: registers its cameras (or reads back a
    registration.json), co-adds one exposure's images in the reference camera's frame with flux
    conserved, and writes `out` and its weight map with the reference camera's TAN-SIP WCS.

    Parameters
    ----------
    rig : str, os.PathLike or dict
        A rig file or a rig dict with image paths (docs/rig-file.md).
    out : str or os.PathLike
        The stack's FITS file; the weight map goes beside it (STACK.fits -> STACK.weight.fits).
    registration : str or os.PathLike, optional
        A registration.json of `skyreg register` on the same rig: its registered cameras are
        stacked, nothing is detected or solved (default: register the rig now).
    reference_camera : str, optional
        The camera whose frame the stack is in ("": the registration's reference camera).
    exposure : str, optional
        The exposure stacked ("": the first).
    method : str, optional
        "mean", "median" or "sigma-clip".
    resample : str, optional
        "lanczos3" or "bilinear".
    clip_sigma : float, optional
        Sigma-clip threshold.
    subtract_background : bool, optional
        Subtract each image's median background before resampling.
    catalog : Catalog, str or os.PathLike, optional
        The catalogue of the registration (default: the shared `default_catalog`; not used with
        `registration`).
    num_threads : int, optional
        Threads of the solves and of the resampling.

    Returns
    -------
    dict
        stacked (bool), reason (why not, "" when stacked), nothing_registered (bool),
        reference_camera, exposure, method, resample, left_out (list of {camera, reason}: views
        not solved), inputs (list of {camera, background_adu, noise_adu, coverage_fraction,
        mean_flux_scale}), stack_path and weight_path (None when not stacked: nothing is
        written), stack_noise_adu, register_ms, stack_ms.

    Raises
    ------
    InputError
        When the rig, an image, the catalogue or the registration cannot be read (or is of
        another rig), a camera or exposure is unknown, an option is out of range, or an output
        file cannot be written.
    """
    if isinstance(rig, (str, os.PathLike)):
        rig = os.fspath(rig)
    native = None if registration is not None else _native_catalog(catalog)
    return _skyreg.stack(rig, os.fspath(out), "" if registration is None else os.fspath(registration),
                         native, reference_camera, exposure, method, resample, clip_sigma,
                         subtract_background, num_threads)
