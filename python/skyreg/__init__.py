"""skyreg: calibrate cameras from the stars, from Python.

The API mirrors the library calls the ``skyreg`` program makes (docs/python.md)::

    import skyreg
    stars = skyreg.detect(array)                       # numpy array or path
    result = skyreg.solve("frame.fits")                # hints from the FITS header
    result = skyreg.solve(array, hints=dict(site=(116.4, 39.9, 50), time="2016-12-07T15:09:29Z",
                                             pointing_azel=(146.4, 43.6, -24.3),
                                             focal_mm=400, pixel_um=6.5, pressure_hpa=1020))
    wcs = astropy.wcs.WCS(result.wcs_header())
    reg = skyreg.register("rig.json")
    summary = skyreg.stack("rig.json", "stack.fits")   # writes stack.fits and stack.weight.fits
    night = skyreg.calibrate_night(["t0.fits", "t1.fits", "t2.fits"], attitude="tied")
    az, el = skyreg.sky.altaz(84.05, -1.20, site=(116.4075, 39.904, 50), time="2016-12-07T15:09:29Z")
    skyreg.batch.run(frames, client=dask.distributed.Client(...), out="results/")

Bad input raises skyreg.InputError (a skyreg.Error and a ValueError) with the library's message; Ctrl-C raises
KeyboardInterrupt at the next stage boundary of a long call (the GIL is released meanwhile).
"""

from . import _skyreg
from ._skyreg import Error, InputError, InternalError, read_image, image_from_array
from ._skyreg import (FLAG_SATURATED, FLAG_BLENDED, FLAG_EDGE, FLAG_TOO_SHARP,
                      FLAG_FIT_FAILED, FLAG_EXTENDED)
from ._results import Record
from .catalog import Catalog, default_catalog
from .detection import detect, DetectionResult
from .solving import (solve, solve_centroids, SolveResult, register, RegistrationResult, stack,
                      installed_deeper_catalogs)
from .night import calibrate_night, NightResult
from . import sky
from . import batch

__all__ = [
    "Error", "InputError", "InternalError", "Record", "Catalog", "default_catalog", "detect",
    "DetectionResult", "solve", "solve_centroids", "SolveResult", "register", "RegistrationResult",
    "stack", "installed_deeper_catalogs", "calibrate_night",
    "NightResult", "sky", "batch",
    "read_image", "image_from_array", "FLAG_SATURATED", "FLAG_BLENDED", "FLAG_EDGE",
    "FLAG_TOO_SHARP", "FLAG_FIT_FAILED", "FLAG_EXTENDED",
]
__version__ = _skyreg.__version__  # CMakeLists.txt project() version, via skyreg/version.h
