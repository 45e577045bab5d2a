"""`pip install .`: the skyreg Python package built by scikit-build over the project's CMake.

PEP 517 through setuptools' backend (pyproject.toml) with scikit-build 0.16 (Debian's
python3-skbuild), which configures the whole CMake project, builds the target `install-python`
(the `_skyreg` pybind11 module, python/CMakeLists.txt) and packs it with python/skyreg/*.py,
the stubs and py.typed. docs/python.md: the commands, and building off Debian.
"""

import os
import re

HERE = os.path.dirname(os.path.abspath(__file__))


def project_version(cmake_lists=os.path.join(HERE, "CMakeLists.txt")):
    """The version of ``project(skyreg VERSION x.y.z ...)`` in CMakeLists.txt.

    That line is the version's one source: the package metadata reads it here, the program and
    the module through the generated skyreg/version.h.

    Parameters
    ----------
    cmake_lists : str
        Path of the top-level CMakeLists.txt.

    Returns
    -------
    str
        The version, such as ``1.2.3``.

    Raises
    ------
    RuntimeError
        When the file has no ``project(skyreg VERSION ...)`` line.
    """
    with open(cmake_lists, encoding="utf-8") as f:
        match = re.search(r"^project\(\s*skyreg\s+VERSION\s+([0-9]+(?:\.[0-9]+)*)", f.read(),
                          re.MULTILINE)
    if not match:
        raise RuntimeError(cmake_lists + ": no 'project(skyreg VERSION x.y.z' line")
    return match.group(1)


def cmake_args():
    """CMake arguments of the package build: Release, no tests, pybind11 from pip if given."""
    args = ["-DSKYREG_BUILD_TESTS=OFF"]
    try:  # pybind11 from PyPI (off Debian, in an isolated build): its CMake config directory
        import pybind11
        args.append("-Dpybind11_DIR=" + pybind11.get_cmake_dir())
    except ImportError:  # Debian's pybind11-dev: found by CMake in /usr/lib/cmake/pybind11
        pass
    return args


if __name__ == "__main__":
    from skbuild import setup  # Debian python3-skbuild (or scikit-build from PyPI)

    setup(
        name="skyreg",
        version=project_version(),
        description="Calibrate cameras from the stars and register several cameras into one frame",
        python_requires=">=3.9",
        install_requires=["numpy"],
        packages=["skyreg"],
        package_dir={"skyreg": "python/skyreg"},
        package_data={"skyreg": ["py.typed", "*.pyi"]},
        cmake_args=cmake_args(),
        cmake_install_target="install-python",
        zip_safe=False,
    )
