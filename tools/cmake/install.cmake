# Install rules and the .deb (included from the top-level CMakeLists.txt).
#   cmake --install build/release --prefix /opt/qmp     bin/qmp, share/qmp/, lib/, include/qmp/
#   cpack --config build/release/CPackConfig.cmake -G DEB   qmp_<v>_amd64.deb + qmp-dev_<v>_amd64.deb
# Two components: runtime (the binary and share/qmp: all `qmp train/eval/...` need) and dev (the
# static libraries, headers and CMake package: find_package(qmp) gives qmp::sim and qmp::rl).
# A Python module would install to ${QMP_INSTALL_PYTHONDIR} (component python); it finds
# share/qmp from its own location, as the binary does.
include(CMakePackageConfigHelpers)

install(TARGETS qmp RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)

install(TARGETS qmp_options qmp_kernels qmp_sim qmp_rl EXPORT qmpTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev)
foreach(layer kernels sim rl)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${layer}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/qmp/${layer}
          COMPONENT dev FILES_MATCHING PATTERN "*.hpp")
endforeach()
install(EXPORT qmpTargets NAMESPACE qmp:: DESTINATION ${QMP_INSTALL_CMAKEDIR} COMPONENT dev)
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/qmpConfig.cmake.in ${PROJECT_BINARY_DIR}/qmpConfig.cmake
                              INSTALL_DESTINATION ${QMP_INSTALL_CMAKEDIR})
# 0.x: a minor release may change the headers, which are the interface.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/qmpConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/qmpConfig.cmake ${PROJECT_BINARY_DIR}/qmpConfigVersion.cmake
        DESTINATION ${QMP_INSTALL_CMAKEDIR} COMPONENT dev)

# ---- the .deb ------------------------------------------------------------------------------
# Build it from the portable preset for machines other than this one: release is -march=native.
set(CPACK_PACKAGE_NAME qmp)
set(CPACK_PACKAGE_VENDOR "qmp")
set(CPACK_PACKAGE_CONTACT "qmp maintainers <qmp@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "GPU-free batched multi-task RL simulator and learner (Q-switch Mixture of Policies)")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_COMPONENTS_ALL runtime dev)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME qmp)
set(CPACK_DEBIAN_DEV_PACKAGE_NAME qmp-dev)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
# The binary's shared libraries (box2d, toml++, fmt, pugixml, xxhash, libgomp, libstdc++) are read
# off it by dpkg-shlibdeps (dpkg-dev); the figures of `qmp report --plots` need matplotlib.
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SUGGESTS "python3, python3-matplotlib")
# The static libraries' users compile against these headers and link these libraries.
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS
    "qmp (= ${PROJECT_VERSION}), cmake, pkg-config, libeigen3-dev (>= 3.4), libbox2d-dev, libtomlplusplus-dev, libfmt-dev, libpugixml-dev, libxxhash-dev, nlohmann-json3-dev, libgomp1")
include(CPack)
cpack_add_component(runtime DISPLAY_NAME "qmp binary and data")
cpack_add_component(dev DISPLAY_NAME "qmp libraries, headers and CMake package" DEPENDS runtime)
