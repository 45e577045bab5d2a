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

    Parameters
    ----------
    path : str or os.PathLike, optional
        The catalogue file (None: the embedded default).
    format : str, optional
        "auto" (detected from the file) or a format name as ``skyreg catalog --format`` takes.
    cache : bool, optional
        Use and write skyreg's binary cache of the file (default True).

    Raises
    ------
    InputError
        When the file cannot be read or is not a catalogue of that format.
    """

    def __init__(self, path=None, format="auto", cache=True):
        self._native = _skyreg.Catalog("" if path is None else str(path), format, cache)

    def __len__(self):
        return len(self._native)

    @property
    def info(self):
        """Summary of the catalogue.

        Returns
        -------
        Record
            path, format, star_count, mag range, epochs, cache status, load_ms.
        """
        return Record(self._native.info)

    def cone(self, ra_deg, dec_deg, radius_deg, mag_max=np.inf):
        """Stars within a cone, brightest first.

        Parameters
        ----------
        ra_deg, dec_deg : float
            ICRS centre of the cone, degrees.
        radius_deg : float
            Radius of the cone, degrees.
        mag_max : float, optional
            Faintest magnitude kept (default: no limit).

        Returns
        -------
        Record
            numpy arrays index, ra_deg, dec_deg, mag, pmra_masyr, pmdec_masyr, parallax_mas,
            epoch_jyear and lists id, name.

        Raises
        ------
        InputError
            When the centre or radius is not finite or out of range.
        """
        index = self._native.cone(float(ra_deg), float(dec_deg), float(radius_deg), float(mag_max))
        columns = self._native.columns(index)
        columns["index"] = index
        return Record(columns)

    def stars(self):
        """Every star of the catalogue.

        Returns
        -------
        Record
            The columns of `cone`, for every star in catalogue order.
        """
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

    Raises
    ------
    InputError
        When ``SKYREG_CATALOG`` names a file that cannot be read as a catalogue.
    """
    global _default
    with _default_lock:
        if _default is None:
            path = os.environ.get("SKYREG_CATALOG", "")
            _default = Catalog(path) if path else Catalog()
        return _default


def native(catalog):
    """The extension's catalogue object behind a catalogue argument.

    Parameters
    ----------
    catalog : Catalog, skyreg._skyreg.Catalog, str, os.PathLike or None
        A catalogue, a path to load, or None for the shared default.

    Returns
    -------
    skyreg._skyreg.Catalog
        The native catalogue the library calls take.
    """
    if catalog is None:
        catalog = default_catalog()
    if isinstance(catalog, Catalog):
        return catalog._native
    if isinstance(catalog, _skyreg.Catalog):
        return catalog
    return Catalog(catalog)._native
