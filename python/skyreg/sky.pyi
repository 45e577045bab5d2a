# Stub of skyreg.sky (made by stubgen, typed by hand; test_stubs_and_docs.py keeps it true).
from typing import Any, Sequence

__all__ = ["altaz", "radec"]

def altaz(ra_deg: Any, dec_deg: Any, site: Sequence[float], time: str, pressure_hpa: float = ...,
          temperature_c: float = ..., humidity: float = ..., wavelength_um: float = ...,
          dut1_s: float = ..., epoch_jyear: float = ..., pmra_masyr: float = ...,
          pmdec_masyr: float = ..., parallax_mas: float = ...) -> tuple[Any, Any]: ...
def radec(az_deg: Any, el_deg: Any, site: Sequence[float], time: str, pressure_hpa: float = ...,
          temperature_c: float = ..., humidity: float = ..., wavelength_um: float = ...,
          dut1_s: float = ...) -> tuple[Any, Any]: ...
