# Stub of skyreg (PEP 561; made by stubgen, typed by hand; test_stubs_and_docs.py keeps it true).
from . import batch as batch, sky as sky
from ._results import Record as Record
from ._skyreg import (Error as Error, FLAG_BLENDED as FLAG_BLENDED, FLAG_EDGE as FLAG_EDGE,
                      FLAG_EXTENDED as FLAG_EXTENDED, FLAG_FIT_FAILED as FLAG_FIT_FAILED,
                      FLAG_SATURATED as FLAG_SATURATED, FLAG_TOO_SHARP as FLAG_TOO_SHARP,
                      InputError as InputError, InternalError as InternalError,
                      image_from_array as image_from_array, read_image as read_image)
from .catalog import Catalog as Catalog, default_catalog as default_catalog
from .detection import DetectionResult as DetectionResult, detect as detect
from .night import NightResult as NightResult, calibrate_night as calibrate_night
from .solving import (RegistrationResult as RegistrationResult, SolveResult as SolveResult,
                      installed_deeper_catalogs as installed_deeper_catalogs, register as register,
                      solve as solve, solve_centroids as solve_centroids, stack as stack)

__version__: str
__all__: list[str]
