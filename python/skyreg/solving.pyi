# Stub of skyreg.solving (made by stubgen, typed by hand; test_stubs_and_docs.py keeps it true).
import os
from typing import Any, Mapping, Optional, Sequence, Union

import astropy.io.fits
import numpy

from . import _skyreg
from ._results import Record as Record
from .catalog import Catalog
from .detection import detection_options as detection_options

SOLVE_OPTION_TABLE: tuple[dict[str, Any], ...]

def solve_options(detection: Optional[Mapping[str, Any]] = ..., blind: bool = ...,
                  **kwargs: Any) -> _skyreg.SolveOptions: ...

class SolveResult(Record):
    def __init__(self, document: Mapping[str, Any], wcs_cards: list[str], stars: Mapping[str, Any],
                 field: Optional[Mapping[str, Any]] = ...) -> None: ...
    @property
    def stars(self) -> Record: ...
    def __reduce__(self) -> tuple[Any, ...]: ...
    @property
    def field(self) -> Optional[Record]: ...
    @property
    def document(self) -> dict[str, Any]: ...
    def wcs_cards(self) -> list[str]: ...
    def wcs_header(self) -> astropy.io.fits.Header: ...

def solve(image: Union[numpy.ndarray, str, os.PathLike[str]],
          hints: Optional[Mapping[str, Any]] = ..., blind: bool = ...,
          catalog: Union[Catalog, str, os.PathLike[str], None] = ..., hdu: int = ...,
          wcs: bool = ..., deep_catalog: Union[str, os.PathLike[str], Sequence[Union[str, os.PathLike[str]]], bool, None] = ...,
          mask: Union[numpy.ndarray, str, os.PathLike[str], None] = ...,
          **options: Any) -> SolveResult: ...

def installed_deeper_catalogs() -> list[str]: ...

def solve_centroids(centroids: Union[numpy.ndarray, Sequence[Sequence[float]]], size: Sequence[int],
                    flux: Union[numpy.ndarray, Sequence[float], None] = ...,
                    hints: Optional[Mapping[str, Any]] = ..., blind: bool = ...,
                    catalog: Union[Catalog, str, os.PathLike[str], None] = ..., wcs: bool = ...,
                    deep_catalog: Union[str, os.PathLike[str], Sequence[Union[str, os.PathLike[str]]], bool, None] = ...,
                    **options: Any) -> SolveResult: ...

class RegistrationResult(Record): ...

def register(rig: Union[str, os.PathLike[str], Mapping[str, Any]],
             catalog: Union[Catalog, str, os.PathLike[str], None] = ...,
             pointing_tolerance_deg: float = ..., seeded_pointing_tolerance_deg: float = ...,
             seed: bool = ..., joint: bool = ..., reference_camera: str = ...,
             num_threads: int = ...) -> RegistrationResult: ...

def stack(rig: Union[str, os.PathLike[str], Mapping[str, Any]], out: Union[str, os.PathLike[str]],
          registration: Union[str, os.PathLike[str], None] = ..., reference_camera: str = ...,
          exposure: str = ..., method: str = ..., resample: str = ..., clip_sigma: float = ...,
          subtract_background: bool = ...,
          catalog: Union[Catalog, str, os.PathLike[str], None] = ...,
          num_threads: int = ...) -> dict[str, Any]: ...
