cmake_minimum_required(VERSION 3.20)
project(basin VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
option(BASIN_WERROR "Treat warnings as errors" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Boost 1.74 REQUIRED)
find_package(TBB REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(Catch2 2 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)

set(BASIN_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
if(BASIN_WERROR)
  list(APPEND BASIN_WARNINGS -Werror)
endif()

# The engine library: every .cpp below engine/ and analysis/ except the executable's main.
# analysis/ holds pure statistics over results; the study layer uses it for summaries.
file(GLOB_RECURSE BASIN_ENGINE_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/engine/*.cpp
     ${CMAKE_SOURCE_DIR}/analysis/*.cpp)
list(FILTER BASIN_ENGINE_SOURCES EXCLUDE REGEX ".*/cli/main\\.cpp$")
add_library(basin_engine STATIC ${BASIN_ENGINE_SOURCES})
target_include_directories(basin_engine PUBLIC ${CMAKE_SOURCE_DIR}/engine ${CMAKE_SOURCE_DIR})
target_include_directories(basin_engine SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
target_link_libraries(basin_engine PUBLIC Eigen3::Eigen Boost::boost TBB::tbb ${HDF5_C_LIBRARIES}
                                          tomlplusplus::tomlplusplus CLI11::CLI11 fmt::fmt Threads::Threads)
target_compile_options(basin_engine PRIVATE ${BASIN_WARNINGS})
target_compile_definitions(basin_engine PUBLIC BASIN_VERSION="${PROJECT_VERSION}"
                                               BASIN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(basin engine/cli/main.cpp)
target_link_libraries(basin PRIVATE basin_engine)
target_compile_options(basin PRIVATE ${BASIN_WARNINGS})

add_executable(basin_bench bench/bench_run.cpp)
target_link_libraries(basin_bench PRIVATE basin_engine)

enable_testing()
add_subdirectory(tests)
