# Stub of skyreg.night (test_stubs_and_docs.py keeps it true).
import os
from typing import Any, Iterable, Mapping, Optional, Union

import numpy

from ._results import Record
from .catalog import Catalog

class NightResult(Record):
    def __init__(self, data: Mapping[str, Any], sky_mask: Optional[numpy.ndarray] = ...) -> None: ...
    @property
    def sky_mask(self) -> Optional[numpy.ndarray]: ...

def calibrate_night(frames: Union[str, os.PathLike[str], Mapping[str, Any],
                                  Iterable[Union[str, os.PathLike[str], numpy.ndarray, Mapping[str, Any]]]],
                    attitude: str = ..., catalog: Union[Catalog, str, os.PathLike[str], None] = ...,
                    hints: Optional[Mapping[str, Any]] = ...,
                    out: Union[str, os.PathLike[str], None] = ...,
                    pointing_tolerance_deg: float = ..., seeded_pointing_tolerance_deg: float = ...,
                    seed: bool = ..., num_threads: int = ..., learn_mask: bool = ...) -> NightResult: ...

__all__: list[str]
