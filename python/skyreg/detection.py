"""Star detection (detect/detect.h)."""

from . import _skyreg

DetectionResult = _skyreg.DetectionResult

_CENTROIDS = {"auto": _skyreg.CentroidMethod.auto, "windowed": _skyreg.CentroidMethod.windowed,
              "fit": _skyreg.CentroidMethod.fit}


def detection_options(**kwargs):
    """Detection options, checked.

    Parameters
    ----------
    **kwargs
        Fields of detect/detect.h DetectionOptions: threshold_sigma, min_area_px, psf_fwhm_px,
        deblend_sigma, deblend_contrast, centroid ("auto", "windowed", "fit"), fit_min_snr,
        saturation_adu, gain_e_per_adu, sharpness_fraction, keep_rejected, max_fwhm_ratio,
        background_mesh_px, max_stars, num_threads.

    Returns
    -------
    skyreg._skyreg.DetectionOptions
        The options, checked as `skyreg detect` checks its flags.

    Raises
    ------
    TypeError
        On an unknown option name.
    InputError
        On a value out of range (the message names the field).
    """
    options = _skyreg.DetectionOptions()
    for name, value in kwargs.items():
        if name == "centroid" and isinstance(value, str):
            if value not in _CENTROIDS:
                raise _skyreg.InputError(
                    f"centroid: expected one of {', '.join(_CENTROIDS)}, got {value!r}")
            value = _CENTROIDS[value]
        if name.startswith("_") or not hasattr(options, name):
            raise TypeError(f"detect: unknown option {name!r}")
        setattr(options, name, value)
    options.check()
    return options


def detect(image, hdu=0, **options):
    """Detects stars in an image.

    Parameters
    ----------
    image : numpy.ndarray, str or os.PathLike
        A numpy array of any image dtype, 2-D or colour 3-D (docs/python.md), or a path
        (FITS, TIFF, PNG, JPEG, camera raw).
    hdu : int, optional
        The FITS HDU to read (0: the first with an image).
    **options
        `detection_options` keywords (threshold_sigma, num_threads, ...).

    Returns
    -------
    DetectionResult
        numpy arrays u_px, v_px (0-based pixel centres, docs/conventions.md),
        position_sigma_px, flux_adu, flux_sigma_adu, peak_adu, background_adu, snr,
        detection_sigma, fwhm_px, ellipticity, theta_rad, area_px, flags (FLAG_* bits), sorted
        by flux, brightest first; and .summary (background, noise, PSF, counts, timings,
        message).

    Raises
    ------
    InputError
        When the image cannot be read or converted, or an option is out of range.
    TypeError
        On an unknown option name.
    """
    return _skyreg.detect(image, detection_options(**options), hdu)
