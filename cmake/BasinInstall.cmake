# `cmake --install build --prefix P` (docs/ARCHITECTURE.md#installing): the executable in
# P/bin, the public headers in P/include/basin/ with the engine's include paths (model/...,
# dynamics/..., stats/...), the static libraries in P/lib, and P/lib/cmake/basin/ with
# basinConfig.cmake, its version file and the exported targets, so that another project does
#
#   find_package(basin REQUIRED)
#   target_link_libraries(app PRIVATE basin::engine)
#
# The layers are exported as basin::model, basin::dynamics, ... basin::cli; basin::engine is
# all of them. examples/ is such a project, built against an installed tree by
# tests/install/install_test.sh.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(BASIN_LAYERS model dynamics sampling stats run perturb io study compare cli)
foreach(layer ${BASIN_LAYERS})
  set_target_properties(basin_${layer} PROPERTIES EXPORT_NAME ${layer})
endforeach()
set_target_properties(basin_engine PROPERTIES EXPORT_NAME engine)
# Inside the build the layers see their include views (build/layers/<layer>); installed, every
# header is under include/basin with the same relative paths.
foreach(layer ${BASIN_LAYERS} engine)
  target_include_directories(basin_${layer} INTERFACE
                             $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/basin>)
endforeach()

install(TARGETS basin RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS basin_engine
        EXPORT basinTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
foreach(layer ${BASIN_LAYERS})
  install(TARGETS basin_${layer} EXPORT basinTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
endforeach()

# Headers: every engine header (dynamics/laws/ included).
install(DIRECTORY ${CMAKE_SOURCE_DIR}/engine/
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/basin
        FILES_MATCHING PATTERN "*.hpp")

set(BASIN_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/basin)
install(EXPORT basinTargets NAMESPACE basin:: DESTINATION ${BASIN_CMAKE_DIR})
configure_package_config_file(${CMAKE_SOURCE_DIR}/cmake/basinConfig.cmake.in
                              ${CMAKE_BINARY_DIR}/basinConfig.cmake
                              INSTALL_DESTINATION ${BASIN_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_BINARY_DIR}/basinConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_BINARY_DIR}/basinConfig.cmake ${CMAKE_BINARY_DIR}/basinConfigVersion.cmake
        DESTINATION ${BASIN_CMAKE_DIR})
