"""SKYREG_CATALOG names the default catalogue of the Python package (docs/python.md)."""

import os
import subprocess
import sys

KSTARS = "/usr/share/kstars/stars.dat"


def run(code, **env):
    full = dict(os.environ, **env)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=full)


def test_skyreg_catalog_names_the_default(tmp_path):
    link = tmp_path / "my_stars.dat"
    os.symlink(KSTARS, link)
    p = run("import skyreg; print(skyreg.default_catalog().info.path)", SKYREG_CATALOG=str(link))
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == str(link)
    missing = tmp_path / "no_such_catalogue.csv"
    p = run("import skyreg; skyreg.default_catalog()", SKYREG_CATALOG=str(missing))
    assert p.returncode != 0 and "InputError" in p.stderr and "no_such_catalogue.csv" in p.stderr
    p = run("import skyreg; print(skyreg.default_catalog().info.path)", SKYREG_CATALOG="")
    assert p.returncode == 0 and p.stdout.strip() == KSTARS, p.stderr
