# Stub of skyreg.detection (made by stubgen, typed by hand; test_stubs_and_docs.py keeps it true).
import os
from typing import Any, Union

import numpy

from . import _skyreg
from ._skyreg import DetectionResult as DetectionResult

def detection_options(**kwargs: Any) -> _skyreg.DetectionOptions: ...
def detect(image: Union[numpy.ndarray, str, os.PathLike[str]], hdu: int = ...,
           **options: Any) -> DetectionResult: ...
