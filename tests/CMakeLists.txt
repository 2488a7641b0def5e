# Each tests/**/test_*.cpp is its own Catch2 executable, so that one broken test file does not
# stop the others from building. Test cases are registered with ctest one by one.
include(Catch)
add_library(basin_catch_main OBJECT catch_main.cpp)
target_link_libraries(basin_catch_main PUBLIC Catch2::Catch2)

file(GLOB_RECURSE BASIN_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src ${BASIN_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} $<TARGET_OBJECTS:basin_catch_main>)
  target_link_libraries(${name} PRIVATE basin_engine Catch2::Catch2)
  target_compile_options(${name} PRIVATE ${BASIN_WARNINGS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE BASIN_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
                                             BASIN_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                             BASIN_EXE="$<TARGET_FILE:basin>")
  add_dependencies(${name} basin)
  # Labels: test files whose name contains "statistical" carry `statistical`; those under
  # tests/study/ run whole studies and carry `study`; the rest are the unit tests (`unit`), which
  # the sanitizer build runs (scripts/sanitize.sh). `-w NoTests` makes a registered name that
  # matches no test case (Catch reads `[` as a tag) fail loudly.
  if(name MATCHES "statistical")
    set(label statistical)
  elseif(src MATCHES "/tests/study/")
    set(label study)
  else()
    set(label unit)
  endif()
  catch_discover_tests(${name} EXTRA_ARGS -w NoTests PROPERTIES LABELS ${label})
endforeach()

# Script tests: tests/**/*_test.sh get the basin executable and a scratch directory;
# tests/**/*_test.py run under Debian's /usr/bin/python3 (numpy, h5py live there).
file(GLOB_RECURSE BASIN_SH_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.sh)
foreach(script ${BASIN_SH_TESTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME ${name} COMMAND bash ${script} $<TARGET_FILE:basin> ${CMAKE_CURRENT_BINARY_DIR}/scratch_${name})
  # Exit 77: a test that cannot run on this machine at all (it says why: no libclang bindings,
  # no MPI, no full-disk device) is shown as skipped, never as passed.
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "BASIN_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
                                          SKIP_RETURN_CODE 77)
  # Script tests run the executable on whole studies: `script` (and `statistical`); those under
  # tests/reliability/ also carry `reliability` (abuse: concurrency, damage, hostile paths,
  # signals, a full disk).
  if(name MATCHES "statistical")
    set_tests_properties(${name} PROPERTIES LABELS "statistical;script")
  elseif(script MATCHES "/tests/reliability/")
    set_tests_properties(${name} PROPERTIES LABELS "reliability;script")
  else()
    set_tests_properties(${name} PROPERTIES LABELS "script")
  endif()
endforeach()
file(GLOB_RECURSE BASIN_PY_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.py)
foreach(script ${BASIN_PY_TESTS})
  get_filename_component(name ${script} NAME_WE)
  add_test(NAME ${name} COMMAND /usr/bin/python3 ${script} $<TARGET_FILE:basin> ${CMAKE_CURRENT_BINARY_DIR}/scratch_${name})
  if(script MATCHES "/tests/reliability/")
    set(py_labels "reliability;script")
  else()
    set(py_labels "script")
  endif()
  # Exit 77, as for the script tests: the interpreter lacks a package (numpy, h5py) or a tool
  # (chromium, plotly) the test needs: skipped, not passed.
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "BASIN_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
                                           LABELS "${py_labels}" SKIP_RETURN_CODE 77)
endforeach()

# Cluster tests (tests/cluster/, docs/CLUSTER.md) exit 77 when the build or the machine has no
# MPI: ctest shows them as skipped instead of passed.
file(GLOB BASIN_CLUSTER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cluster/*_test.sh)
foreach(script ${BASIN_CLUSTER_TESTS})
  get_filename_component(name ${script} NAME_WE)
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 LABELS "cluster;script")
endforeach()
