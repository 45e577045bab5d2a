"""The version from one place: `project(skyreg VERSION x.y.z)` in CMakeLists.txt.

`skyreg --version`, `skyreg version`, `skyreg.__version__` and the package metadata that
setup.py gives pip must all equal the version on that line, read here with a regex of this
test's own (not setup.py's); tools/pip_install_check.sh also checks the installed
distribution's metadata (importlib.metadata) against it.
"""

import importlib.util
import os
import re
import subprocess

import skyreg

from conftest import REPO


def cmake_project_version():
    with open(os.path.join(REPO, "CMakeLists.txt"), encoding="utf-8") as f:
        for line in f:
            m = re.match(r"\s*project\s*\(\s*skyreg\b.*\bVERSION\s+(\S+)", line)
            if m:
                return m.group(1)
    raise AssertionError("CMakeLists.txt has no project(skyreg VERSION ...) line")


def test_program_module_and_metadata_agree_with_cmake(exe):
    want = cmake_project_version()
    assert re.fullmatch(r"[0-9]+\.[0-9]+\.[0-9]+", want)
    for args in (["--version"], ["version"]):
        out = subprocess.run([exe, *args], capture_output=True, text=True, check=True).stdout
        assert out.strip() == "skyreg " + want, args
    assert skyreg.__version__ == want
    assert skyreg._skyreg.__version__ == want
    spec = importlib.util.spec_from_file_location("skyreg_setup", os.path.join(REPO, "setup.py"))
    setup_module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(setup_module)  # setup() runs only as __main__
    assert setup_module.project_version() == want


def test_no_second_version_literal():
    # The version string appears in the sources only on CMakeLists.txt's project() line.
    want = cmake_project_version()
    hits = []
    for top in ("python", "src", "setup.py", "pyproject.toml", "cmake"):
        root = os.path.join(REPO, top)
        paths = [root] if os.path.isfile(root) else [
            os.path.join(d, n) for d, _, names in os.walk(root) for n in names]
        for path in paths:
            if not path.endswith((".py", ".pyi", ".cc", ".h", ".in", ".toml", ".txt", ".cmake")):
                continue
            with open(path, encoding="utf-8", errors="replace") as f:
                if re.search(r"['\"]" + re.escape(want) + r"['\"]", f.read()):
                    hits.append(os.path.relpath(path, REPO))
    assert hits == []
