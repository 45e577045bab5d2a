# The Python package: the pybind11 extension skyreg._skyreg plus the pure-Python files of
# python/skyreg/, assembled in ${PROJECT_BINARY_DIR}/python so that
#   PYTHONPATH=build/python /usr/bin/python3 -c 'import skyreg'
# works after the normal build. Needs Debian's pybind11-dev and python3-dev (tools/install_deps.sh);
# without pybind11 the package is skipped with a message and the rest builds as before.
# The interpreter is Debian's /usr/bin/python3 (numpy, astropy, distributed live there), not
# whatever `python3` is first on PATH.
# A sanitizer build (make asan) would give an extension that the unsanitized interpreter cannot
# load (the ASan runtime must come first): the package and its tests are left out there.
if(SKYREG_SANITIZE)
  message(STATUS "skyreg: SKYREG_SANITIZE: the Python package is not built")
  return()
endif()
if(EXISTS /usr/bin/python3 AND NOT DEFINED PYTHON_EXECUTABLE)
  set(PYTHON_EXECUTABLE /usr/bin/python3)
endif()
find_package(pybind11 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(STATUS "skyreg: pybind11 not found (Debian pybind11-dev): the Python package is not built")
  return()
endif()

set(SKYREG_PYTHON_DIR ${PROJECT_BINARY_DIR}/python)
# NO_EXTRAS: no link-time optimisation (it made this link take minutes on 2 busy cores).
pybind11_add_module(skyreg_python MODULE NO_EXTRAS src/skyreg_module.cc src/solve_bindings.cc
                    src/field.cc src/night_bindings.cc)
set(SKYREG_PYTHON_DEPS skyreg_util)
foreach(module ${SKYREG_MODULES})
  if(TARGET skyreg_${module})
    list(APPEND SKYREG_PYTHON_DEPS skyreg_${module})
  endif()
endforeach()
target_link_libraries(skyreg_python PRIVATE ${SKYREG_PYTHON_DEPS} nlohmann_json::nlohmann_json
                      PkgConfig::WCSLIB)
target_include_directories(skyreg_python PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src
                           ${PROJECT_BINARY_DIR}/generated)  # skyreg/version.h
set_target_properties(skyreg_python PROPERTIES
  OUTPUT_NAME _skyreg
  LIBRARY_OUTPUT_DIRECTORY ${SKYREG_PYTHON_DIR}/skyreg)

# The pure-Python files (and the stubs, py.typed), copied beside the extension on every build that changes them.
file(GLOB SKYREG_PYTHON_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/skyreg/*.py
     ${CMAKE_CURRENT_SOURCE_DIR}/skyreg/*.pyi ${CMAKE_CURRENT_SOURCE_DIR}/skyreg/py.typed)
set(SKYREG_PYTHON_COPIES)
foreach(file ${SKYREG_PYTHON_FILES})
  get_filename_component(name ${file} NAME)
  add_custom_command(OUTPUT ${SKYREG_PYTHON_DIR}/skyreg/${name}
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${file} ${SKYREG_PYTHON_DIR}/skyreg/${name}
                     DEPENDS ${file})
  list(APPEND SKYREG_PYTHON_COPIES ${SKYREG_PYTHON_DIR}/skyreg/${name})
endforeach()
add_custom_target(skyreg_python_files ALL DEPENDS ${SKYREG_PYTHON_COPIES})
add_dependencies(skyreg_python skyreg_python_files)
# The skyreg program beside the package, so Python can compare with the CLI and tests find it.
if(TARGET skyreg)
  add_dependencies(skyreg_python skyreg)
endif()

# Installed as the component "python". Under scikit-build (`pip install .`, setup.py) only the
# module: setuptools packs it with python/skyreg/*.py, the stubs and py.typed, and skbuild takes
# what lands in python/skyreg/ of its install prefix as part of that package. The target
# install-python builds the module (and what it links) and installs just that component, so the
# package build compiles no tests.
if(SKBUILD)
  install(TARGETS skyreg_python LIBRARY DESTINATION python/skyreg COMPONENT python)
else()
  install(DIRECTORY ${SKYREG_PYTHON_DIR}/skyreg DESTINATION lib/python3/dist-packages
          COMPONENT python FILES_MATCHING PATTERN "*.py" PATTERN "*.pyi" PATTERN "py.typed"
          PATTERN "*.so")
endif()
add_custom_target(install-python
                  COMMAND ${CMAKE_COMMAND} --install ${PROJECT_BINARY_DIR} --component python
                  DEPENDS skyreg_python
                  COMMENT "Installing the Python package (component python)")

# The pytest suite (python/tests), one CTest test. Exit 5 (no test collected) fails it: the
# suite always has tests. Slow Dask test included; each test takes seconds.
if(SKYREG_BUILD_TESTS)
  add_test(NAME Python.Pytest
           COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(Python.Pytest PROPERTIES
    ENVIRONMENT "PYTHONPATH=${SKYREG_PYTHON_DIR};SKYREG_EXE=$<TARGET_FILE:skyreg>;SKYREG_SHARED_DATA_DIR=${PROJECT_SOURCE_DIR}/../shared/data"
    TIMEOUT 600)
endif()
