"""skyreg's exceptions: InputError is both a skyreg.Error and a ValueError, raised by the
library (C++) and by the Python layer alike, with the message naming what was wrong."""

import pytest

import skyreg


def test_exception_hierarchy():
    assert issubclass(skyreg.InputError, skyreg.Error)
    assert issubclass(skyreg.InputError, ValueError)
    assert issubclass(skyreg.InternalError, skyreg.Error)
    assert issubclass(skyreg.Error, RuntimeError)
    assert skyreg.InputError.__module__ == "skyreg"


def test_library_input_error_is_caught_as_both(tmp_path):
    missing = tmp_path / "no_such_frame.fits"
    with pytest.raises(ValueError, match="no_such_frame.fits"):
        skyreg.solve(str(missing))
    with pytest.raises(skyreg.Error, match="no_such_frame.fits"):
        skyreg.detect(str(missing))
    with pytest.raises(skyreg.InputError, match="pointing_tolerance_deg"):
        skyreg.solve(str(missing), pointing_tolerance_deg=-1.0)


def test_python_layer_input_error_is_caught_as_both():
    with pytest.raises(skyreg.Error, match="centroid"):
        skyreg.detect("x.fits", centroid="median")
    with pytest.raises(ValueError, match="centroid"):
        skyreg.detect("x.fits", centroid="median")
