# A project that uses an installed basin (docs/ARCHITECTURE.md#installing):
#
#   cmake --install build --prefix "$PWD/prefix"
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH="$PWD/prefix"
#   cmake --build build-examples && ./build-examples/closed_loop_v
#
# tests/install/install_test.sh does exactly this and checks the output.
cmake_minimum_required(VERSION 3.20)
project(basin_examples LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(basin 0.1 REQUIRED)

add_executable(closed_loop_v closed_loop_v.cpp)
target_link_libraries(closed_loop_v PRIVATE basin::engine)
