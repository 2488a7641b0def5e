# The Python package `basin` (python/basin/, pure Python) and its optional compiled extension
# `basin._core` (basin_core.cpp, pybind11). Both land in ${CMAKE_BINARY_DIR}/python/basin/, so
#   PYTHONPATH=build/python /usr/bin/python3 -c 'import basin'
# imports the package of this source tree with the extension of this build (docs/PYTHON.md).
# Without pybind11 (Debian: pybind11-dev) or under the sanitizer build the extension is skipped;
# the package then reads results files but basin.simulate/trajectory/equilibria raise.

set(BASIN_PY_OUT ${CMAKE_BINARY_DIR}/python/basin)
file(MAKE_DIRECTORY ${BASIN_PY_OUT})
# The pure-Python modules, linked one by one (a new module is picked up at the next build).
file(GLOB BASIN_PY_MODULES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/basin/*.py)
foreach(mod ${BASIN_PY_MODULES})
  get_filename_component(base ${mod} NAME)
  file(CREATE_LINK ${mod} ${BASIN_PY_OUT}/${base} SYMBOLIC)
endforeach()

if(BASIN_SANITIZE)
  message(STATUS "basin._core: skipped in the sanitizer build (Python cannot load ASan modules)")
  return()
endif()

# Debian's interpreter: the `python3` first on PATH may be another one, without numpy.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(STATUS "basin._core: pybind11 not found (apt-get install pybind11-dev python3-dev); "
                 "the Python package is built without its extension")
  return()
endif()

pybind11_add_module(basin_core MODULE basin_core.cpp)
set_target_properties(basin_core PROPERTIES OUTPUT_NAME _core LIBRARY_OUTPUT_DIRECTORY
                                                               ${BASIN_PY_OUT})
target_link_libraries(basin_core PRIVATE basin_study basin_io)
target_compile_options(basin_core PRIVATE ${BASIN_WARNINGS})

# `basin report` / `basin sensitivity` (engine/cli/cmd_report.cpp) put this directory on
# PYTHONPATH too, so that a `.partial` journal (which needs basin._core) can be reported.
target_compile_definitions(basin_cli PRIVATE BASIN_PYTHON_BUILD_DIR="${CMAKE_BINARY_DIR}/python")
