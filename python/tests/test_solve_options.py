"""The solve options table (solve/solve_options_table.h) as Python sees it: every row is a
keyword of skyreg.solve_options(), a property of SolveOptions, a JSON key and a `skyreg solve`
flag; values round-trip; bad values are refused as the CLI refuses them."""

import inspect
import math
import re
import subprocess

import pytest

import skyreg
from skyreg import _skyreg
from skyreg.solving import SOLVE_OPTION_TABLE, solve_options


def other_value(row):
    """A value of the row different from its default, inside its range."""
    d = row["default"]
    kind = row["kind"]
    if kind == "bool":
        return not d
    if kind == "choice":
        return next(c for c in row["choices"] if c != d)
    if kind == "flags":
        return 5 if d != 5 else 6
    if kind == "integer":
        return int(row["hi"]) if d != row["hi"] else int(row["lo"])
    if d is None:
        return 12.5
    v = row["lo"] + 0.25 * (row["hi"] - row["lo"])
    return v if v != d else row["lo"] + 0.5 * (row["hi"] - row["lo"])


def test_table_has_every_option_python_knew_and_more():
    names = [row["name"] for row in SOLVE_OPTION_TABLE]
    # The options Python had before the table, and reference_density_factor, which it lacked.
    for name in ("mode", "fov_min_deg", "fov_max_deg", "pointing_tolerance_deg", "focal_tolerance",
                 "parity", "reference_mag_max", "max_observed_stars", "calibrate",
                 "rematch_gate_px", "refined_gate_px", "reference_density_factor"):
        assert name in names
    assert len(set(names)) == len(names)


@pytest.mark.parametrize("row", SOLVE_OPTION_TABLE, ids=lambda r: r["name"])
def test_every_row_is_reachable_and_round_trips(row, exe):
    name, value = row["name"], other_value(row)
    options = solve_options(**{name: value})
    assert getattr(options, name) == value
    # JSON (SolveOptionsToJson / SolveOptionsFromJson): the key is the row's name.
    d = options.to_dict()
    assert d[name] == value
    back = _skyreg.SolveOptions.from_dict(d)
    assert getattr(back, name) == value
    # Only that option moved.
    defaults = _skyreg.SolveOptions().to_dict()
    assert {k: v for k, v in d.items() if k != name} == {k: v for k, v in defaults.items() if k != name}
    # The signature and the docstring list it, with the table's default.
    param = inspect.signature(solve_options).parameters[name]
    assert param.default == row["default"]
    assert name in solve_options.__doc__
    # The CLI has the flag, with the table's range in its help, for solve and batch.
    for command in ("solve", "batch"):
        help_text = subprocess.run([exe, command, "--help"], capture_output=True, text=True).stdout
        assert re.search(r"^\s+" + re.escape(row["cli_flag"]) + r"\b", help_text, re.M), (command, row)
        assert row["range"] in help_text


def test_bad_values_are_refused_naming_the_option():
    cases = [("focal_tolerance", math.inf), ("focal_tolerance", math.nan), ("focal_tolerance", 0.5),
             ("focal_tolerance", "0.1"), ("focal_tolerance", True), ("pointing_tolerance_deg", 1e400),
             ("max_observed_stars", -1), ("max_observed_stars", 2.5), ("max_observed_stars", 10.0),
             ("max_observed_stars", 10**30), ("parity", 2), ("calibrate", 1), ("mode", "Blind"),
             ("exclude_flags", -1), ("reference_density_factor", -0.5), ("rematch_gate_px", 0),
             ("reference_mag_max", math.inf)]
    for name, value in cases:
        with pytest.raises(skyreg.InputError, match=name) as info:
            solve_options(**{name: value})
        assert "must be" in str(info.value), (name, value, str(info.value))
    # None unsets the magnitude limit (the default); numpy scalars are numbers.
    import numpy as np
    assert solve_options(reference_mag_max=None).reference_mag_max is None
    assert solve_options(max_observed_stars=np.int64(50)).max_observed_stars == 50
    assert solve_options(focal_tolerance=np.float32(0.25)).focal_tolerance == 0.25
    with pytest.raises(skyreg.InputError, match="unknown key"):
        _skyreg.SolveOptions.from_dict({"focal_tol": 0.1})


def test_register_and_batch_options_are_checked_before_any_work(tmp_path):
    # The rig file does not exist: the option is refused first, naming it.
    with pytest.raises(skyreg.InputError, match="pointing_tolerance_deg"):
        skyreg.register(tmp_path / "absent.json", pointing_tolerance_deg=math.inf)
    with pytest.raises(skyreg.InputError, match="seeded pointing tolerance"):
        skyreg.register(tmp_path / "absent.json", seeded_pointing_tolerance_deg=math.nan)
    for name, value in (("seed_max_move_deg", math.inf), ("seed_pointing_tolerance_deg", 0),
                        ("seed_focal_tolerance", math.nan), ("chain_length", 0)):
        with pytest.raises(skyreg.InputError, match=name):
            skyreg.batch.options(**{name: value})
    with pytest.raises(skyreg.InputError, match="focal_tolerance"):
        skyreg.batch.options(focal_tolerance=math.inf)
