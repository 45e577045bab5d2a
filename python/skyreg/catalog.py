"""Star catalogues (catalog/catalog.h)."""

import os
import threading

import numpy as np

from . import _skyreg
from ._results import Record


class Catalog:
    """A star catalogue with cone searches.

    ``Catalog()`` loads the embedded default (KStars stars.dat, 126k stars to V 9, through
    skyreg's binary cache); ``Catalog(path, format="auto")`` any catalogue skyreg reads (KStars
    text/binary, Hipparcos, Tycho-2, CSV/Gaia). Positions are ICRS degrees at each star's epoch.
    """

    def __init__(self, path=None, format="auto", cache=True):
        self._native = _skyreg.Catalog("" if path is None else str(path), format, cache)

    def __len__(self):
        return len(self._native)

    @property
    def info(self):
        """Summary: path, format, star_count, mag range, epochs, cache status, load_ms."""
        return Record(self._native.info)

    def cone(self, ra_deg, dec_deg, radius_deg, mag_max=np.inf):
        """Stars within radius_deg of (ra_deg, dec_deg) with mag <= mag_max, brightest first:
        a Record of numpy arrays (index, ra_deg, dec_deg, mag, pmra_masyr, pmdec_masyr,
        parallax_mas, epoch_jyear) and lists (id, name)."""
        index = self._native.cone(float(ra_deg), float(dec_deg), float(radius_deg), float(mag_max))
        columns = self._native.columns(index)
        columns["index"] = index
        return Record(columns)

    def stars(self):
        """Every star as columns (as cone())."""
        columns = self._native.columns(None)
        columns["index"] = np.arange(len(self), dtype=np.uint32)
        return Record(columns)

    def __repr__(self):
        return f"<skyreg.Catalog {self._native.info['report']}>"


_default = None
_default_lock = threading.Lock()


def default_catalog():
    """The default catalogue, loaded once per process and shared.

    Returns
    -------
    Catalog
        The catalogue file named by the environment variable ``SKYREG_CATALOG`` (any format
        `Catalog` reads, detected from the file) when it is set and not empty, else the
        embedded default (Debian's KStars ``stars.dat``). Read when first called.
    """
    global _default
    with _default_lock:
        if _default is None:
            path = os.environ.get("SKYREG_CATALOG", "")
            _default = Catalog(path) if path else Catalog()
        return _default


def native(catalog):
    """The extension's catalogue object behind `catalog` (None: the shared default)."""
    if catalog is None:
        catalog = default_catalog()
    if isinstance(catalog, Catalog):
        return catalog._native
    if isinstance(catalog, _skyreg.Catalog):
        return catalog
    return Catalog(catalog)._native
