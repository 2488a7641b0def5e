cmake_minimum_required(VERSION 3.20)
project(basin VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
option(BASIN_WERROR "Treat warnings as errors" OFF)
option(BASIN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(BASIN_BENCH "Build the benchmark basin_bench" ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)  # the static layers link into the Python module

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Boost 1.74 REQUIRED)
find_package(TBB REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C HL)  # HL: dimension scales (H5DS)
find_package(Catch2 2 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
find_package(NLopt 2.7 REQUIRED)  # falsify's refinement methods (libnlopt-cxx-dev)
find_package(ZLIB REQUIRED)  # the results file compresses its chunks itself (io/h5.cpp)
# xsimd (header-only) for the lane kernels (engine/run/lanes.hpp). Its CMake package names an
# xtl target that Debian's libxsimd-dev does not need, so only the header is looked up.
find_path(XSIMD_INCLUDE_DIR xsimd/xsimd.hpp REQUIRED)
# MPI is optional: `mpirun -n P basin run` (docs/CLUSTER.md). Without it basin builds and says so
# when started by an MPI launcher.
find_package(MPI COMPONENTS C QUIET)
option(BASIN_MPI "Run one study over MPI ranks (needs MPI, e.g. libopenmpi-dev)" ${MPI_C_FOUND})
if(BASIN_MPI AND NOT MPI_C_FOUND)
  message(FATAL_ERROR "BASIN_MPI=ON but CMake found no MPI (install libopenmpi-dev)")
endif()
message(STATUS "basin: MPI runner ${BASIN_MPI}")

set(BASIN_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
if(BASIN_WERROR)
  list(APPEND BASIN_WARNINGS -Werror)
endif()
# No contraction into fused multiply-adds by the compiler: a contraction would round differently
# from the separate operations wherever the compiler chose to make one, so the SIMD lanes and the
# scalar path (run/lane_kernel.hpp) could disagree, and results would depend on -march. The lane
# kernels write their fused multiply-adds explicitly, at the same places for every width.
add_compile_options(-ffp-contract=off)
if(BASIN_SANITIZE)
  # Every target, tests included: the sanitizers must see all code that touches memory.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---- The engine, one library per layer (docs/ARCHITECTURE.md) ------------------------------
# Each layer compiles against an include view that holds only itself and the layers below it
# (symbolic links under build/layers/<layer>/), so an #include that runs upward does not
# compile, and each links only the layers below it.
#
#   model → dynamics, sampling, stats → run, perturb → io → study → compare → cli → basin
#
# basin_layer(NAME [SOURCES file...] [DEPS layer...] [LIBS target...])
# builds engine/NAME/*.cpp (or the given SOURCES) into basin_NAME.
function(basin_layer name)
  cmake_parse_arguments(L "" "" "SOURCES;DEPS;LIBS" ${ARGN})
  set(view ${CMAKE_BINARY_DIR}/layers/${name})
  file(MAKE_DIRECTORY ${view})
  set(dirs ${name})
  foreach(dep ${L_DEPS})
    get_property(dep_dirs GLOBAL PROPERTY BASIN_LAYER_DIRS_${dep})
    list(APPEND dirs ${dep_dirs})
  endforeach()
  list(REMOVE_DUPLICATES dirs)
  set_property(GLOBAL PROPERTY BASIN_LAYER_DIRS_${name} ${dirs})
  foreach(d ${dirs})
    if(EXISTS ${CMAKE_SOURCE_DIR}/engine/${d})
      file(CREATE_LINK ${CMAKE_SOURCE_DIR}/engine/${d} ${view}/${d} SYMBOLIC)
    endif()
  endforeach()
  if(NOT L_SOURCES)
    file(GLOB L_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/engine/${name}/*.cpp)
  endif()
  add_library(basin_${name} STATIC ${L_SOURCES})
  target_include_directories(basin_${name} PUBLIC $<BUILD_INTERFACE:${view}>)
  target_include_directories(basin_${name} SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
  foreach(dep ${L_DEPS})
    target_link_libraries(basin_${name} PUBLIC basin_${dep})
  endforeach()
  target_link_libraries(basin_${name} PUBLIC ${L_LIBS})
  target_compile_options(basin_${name} PRIVATE ${BASIN_WARNINGS})
  target_compile_definitions(basin_${name} PUBLIC BASIN_VERSION="${PROJECT_VERSION}")
endfunction()

basin_layer(model LIBS Eigen3::Eigen fmt::fmt)
basin_layer(dynamics DEPS model)
basin_layer(sampling DEPS model)
basin_layer(stats DEPS model)
basin_layer(run DEPS dynamics LIBS Boost::boost)
target_include_directories(basin_run SYSTEM PRIVATE ${XSIMD_INCLUDE_DIR})
# The lane kernels per instruction set, chosen at run time (engine/run/lanes.cpp).
set_source_files_properties(${CMAKE_SOURCE_DIR}/engine/run/lanes_avx512.cpp PROPERTIES
                            COMPILE_OPTIONS "-mavx512f;-Wno-uninitialized")  # GCC 12 false positive in avx512fintrin.h
set_source_files_properties(${CMAKE_SOURCE_DIR}/engine/run/lanes_avx2.cpp PROPERTIES
                            COMPILE_OPTIONS "-mavx2;-mfma")
set_source_files_properties(${CMAKE_SOURCE_DIR}/engine/run/lanes_fma.cpp PROPERTIES
                            COMPILE_OPTIONS "-mfma")
if(BASIN_SANITIZE)
  # The kernels are pure arithmetic on the lanes' slots, which the instrumented driver
  # (lanes.cpp) owns; instrumented, each of these units took over five minutes to compile.
  foreach(k lanes_avx512 lanes_avx2 lanes_fma lanes_base)
    set_property(SOURCE ${CMAKE_SOURCE_DIR}/engine/run/${k}.cpp APPEND PROPERTY COMPILE_OPTIONS
                 -fno-sanitize=all)
  endforeach()
endif()
basin_layer(perturb DEPS dynamics sampling)
basin_layer(io DEPS perturb LIBS ${HDF5_C_HL_LIBRARIES} ${HDF5_C_LIBRARIES} tomlplusplus::tomlplusplus
            ZLIB::ZLIB)
file(GLOB BASIN_STUDY_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/engine/study/*.cpp)
if(NOT BASIN_MPI)
  list(FILTER BASIN_STUDY_SOURCES EXCLUDE REGEX ".*/study/mpi_runner\\.cpp$")
endif()
basin_layer(study SOURCES ${BASIN_STUDY_SOURCES} DEPS run perturb io stats
            LIBS TBB::tbb Threads::Threads NLopt::nlopt)
if(BASIN_MPI)
  target_link_libraries(basin_study PUBLIC MPI::MPI_C)
  target_compile_definitions(basin_study PUBLIC BASIN_HAVE_MPI=1)
  # The C API only: mpi.h would otherwise pull in the deprecated C++ bindings from C++ code.
  target_compile_definitions(basin_study PRIVATE OMPI_SKIP_MPICXX=1 MPICH_SKIP_MPICXX=1)
endif()
basin_layer(compare DEPS io stats study)
file(GLOB BASIN_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/engine/cli/*.cpp)
list(FILTER BASIN_CLI_SOURCES EXCLUDE REGEX ".*/cli/main\\.cpp$")
basin_layer(cli SOURCES ${BASIN_CLI_SOURCES} DEPS compare LIBS CLI11::CLI11)
# For the tests (the build tree only: an installed basin does not know its sources).
target_compile_definitions(basin_cli PUBLIC $<BUILD_INTERFACE:BASIN_SOURCE_DIR="${CMAKE_SOURCE_DIR}">)

# The whole engine, for the executable, the tests and the benchmark.
add_library(basin_engine INTERFACE)
target_link_libraries(basin_engine INTERFACE basin_cli)

add_executable(basin engine/cli/main.cpp)
target_link_libraries(basin PRIVATE basin_engine)
target_compile_options(basin PRIVATE ${BASIN_WARNINGS})

# The benchmark (bench/README.md). No test runs it; the sanitizer build leaves it out, where its
# instrumented-number kernels (bench_flops.cpp) took a tenth of the build.
if(BASIN_BENCH)
  add_executable(basin_bench bench/bench_run.cpp bench/bench_kinds.cpp bench/bench_flops.cpp)
  target_include_directories(basin_bench SYSTEM PRIVATE ${XSIMD_INCLUDE_DIR})
  target_link_libraries(basin_bench PRIVATE basin_engine)
  target_compile_options(basin_bench PRIVATE ${BASIN_WARNINGS})
endif()

add_subdirectory(python)
include(cmake/BasinInstall.cmake)  # cmake --install: headers, libraries, basinConfig.cmake

enable_testing()
add_subdirectory(tests)
