cmake_minimum_required(VERSION 3.25)
project(qmp VERSION 0.1.0 LANGUAGES CXX)

# ---- build options -------------------------------------------------------------------------
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
option(QMP_NATIVE "Compile for this CPU (-march=native); OFF gives a portable x86-64-v2 build" ON)
option(QMP_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(QMP_FRAME_POINTERS "Keep frame pointers (for perf call graphs)" OFF)
option(QMP_BUILD_BENCH "Build the Google Benchmark suites when libbenchmark-dev is found" ON)
option(QMP_WITH_PEERS "Build the MuJoCo / libtorch comparisons when those packages are found" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

include(GNUInstallDirs)
# BUILD_TESTING (default ON): the GoogleTest suites and the script tests; needs libgtest-dev.
include(CTest)

# Where `cmake --install` puts qmp's read-only data (presets, maze layouts, MJCF models, the
# figures script) and, for a Python module, its package directory (Debian's layout). The
# binaries find the data relative to themselves (sim/io/data_path.hpp), so both stay relative.
set(QMP_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/qmp CACHE STRING "Data directory, relative to the prefix")
set(QMP_INSTALL_PYTHONDIR lib/python3/dist-packages CACHE STRING "Python module directory, relative to the prefix")
set(QMP_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/qmp)

# Flags every qmp translation unit and every consumer of the installed libraries needs: the ISA
# (Eigen's fixed-size types must agree on alignment across the boundary) and the sanitizers.
# The warnings are for qmp's own build only.
add_library(qmp_options INTERFACE)
set_target_properties(qmp_options PROPERTIES EXPORT_NAME options)
# -fno-math-errno: nothing reads errno, and with it GCC cannot vectorise sqrt/exp loops.
target_compile_options(qmp_options INTERFACE "$<BUILD_INTERFACE:-Wall;-Wextra;-Wno-unused-parameter>" -fno-math-errno)
# GCC 12.1-12.2 false positives (both fixed in 12.3), kept out of the build log so that qmp's own
# warnings are seen: "'__Y' is used uninitialized" from inside the AVX-512 intrinsics headers
# (PR 105593; the forced include silences those headers' lines only), and -Wrestrict on
# std::string assignment and concatenation (PR 105329, libstdc++'s own inlined code).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12
   AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 12.3)
  target_compile_options(qmp_options INTERFACE
    "$<BUILD_INTERFACE:$<$<COMPILE_LANGUAGE:CXX>:-include;${CMAKE_CURRENT_SOURCE_DIR}/tools/cmake/gcc12_immintrin.hpp;-Wno-restrict>>")
endif()
if(QMP_NATIVE)
  target_compile_options(qmp_options INTERFACE -march=native)
else()
  target_compile_options(qmp_options INTERFACE -march=x86-64-v2)
endif()
if(QMP_FRAME_POINTERS)
  target_compile_options(qmp_options INTERFACE -fno-omit-frame-pointer -mno-omit-leaf-frame-pointer)
endif()
if(QMP_SANITIZE)
  target_compile_options(qmp_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                               -fno-sanitize-recover=undefined)
  target_link_options(qmp_options INTERFACE -fsanitize=address,undefined)
endif()
# We thread across networks / instances ourselves; Eigen must never split a product on its own
# (that would also make results depend on the thread count).
target_compile_definitions(qmp_options INTERFACE EIGEN_DONT_PARALLELIZE)

# ---- dependencies (all from Debian; tools/setup.sh installs them) ---------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(box2d REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(fmt REQUIRED)
find_package(PkgConfig REQUIRED)
# toml++ and pugixml through Debian's CMake configs, else their pkg-config files. The target
# chosen goes in <var>, recorded for the installed package config (tools/cmake/qmpConfig.cmake.in),
# which repeats the choice.
macro(qmp_find_config_or_pkgconfig var package target pc_prefix pc_module)
  find_package(${package} CONFIG QUIET)
  if(TARGET ${target})
    set(${var} ${target})
  else()
    pkg_check_modules(${pc_prefix} REQUIRED IMPORTED_TARGET ${pc_module})
    set(${var} PkgConfig::${pc_prefix})
  endif()
endmacro()
qmp_find_config_or_pkgconfig(QMP_TOML_TARGET tomlplusplus tomlplusplus::tomlplusplus TOMLPP tomlplusplus)
qmp_find_config_or_pkgconfig(QMP_PUGIXML_TARGET pugixml pugixml::pugixml PUGIXML pugixml)
# libxxhash-dev ships only a pkg-config file.
pkg_check_modules(XXHASH REQUIRED IMPORTED_TARGET libxxhash)
target_link_libraries(qmp_options INTERFACE Eigen3::Eigen OpenMP::OpenMP_CXX)

# Reference peers: used only when found.
set(QMP_HAVE_MUJOCO OFF)
set(QMP_HAVE_TORCH OFF)
if(QMP_WITH_PEERS)
  # libmujoco-dev's CMake config (mujoco::mujoco), else the bare library and header.
  add_library(qmp_mujoco INTERFACE)
  find_package(mujoco CONFIG QUIET)
  if(TARGET mujoco::mujoco)
    set(QMP_HAVE_MUJOCO ON)
    target_link_libraries(qmp_mujoco INTERFACE mujoco::mujoco)
  else()
    find_library(MUJOCO_LIBRARY NAMES mujoco)
    find_path(MUJOCO_INCLUDE_DIR NAMES mujoco/mujoco.h)
    if(MUJOCO_LIBRARY AND MUJOCO_INCLUDE_DIR)
      set(QMP_HAVE_MUJOCO ON)
      target_include_directories(qmp_mujoco INTERFACE ${MUJOCO_INCLUDE_DIR})
      target_link_libraries(qmp_mujoco INTERFACE ${MUJOCO_LIBRARY})
    endif()
  endif()
  target_compile_definitions(qmp_mujoco INTERFACE QMP_HAVE_MUJOCO=1)
  # libtorch does not build under the sanitizers' runtime cleanly; it is a benchmark peer only.
  if(NOT QMP_SANITIZE)
    find_package(Torch QUIET)
    if(Torch_FOUND)
      set(QMP_HAVE_TORCH ON)
    endif()
  endif()
endif()
message(STATUS "qmp: native=${QMP_NATIVE} sanitize=${QMP_SANITIZE} mujoco=${QMP_HAVE_MUJOCO} torch=${QMP_HAVE_TORCH}")

# ---- the layers -----------------------------------------------------------------------------
# Sources are collected per folder so that adding a file never means editing a shared list.
# The commit the build is made from, for the records runs and sweeps keep (summary.json,
# sweep.json): git describe at every build (tools/cmake/build_commit.cmake), written into a
# source of qmp_rl only when it changes. Run once here too, so the file exists at configure time.
set(QMP_BUILD_COMMIT_SOURCE ${PROJECT_BINARY_DIR}/generated/build_commit.cpp)
set(QMP_BUILD_COMMIT_COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${QMP_BUILD_COMMIT_SOURCE}
                             -P ${PROJECT_SOURCE_DIR}/tools/cmake/build_commit.cmake)
execute_process(COMMAND ${QMP_BUILD_COMMIT_COMMAND})
add_custom_target(qmp_build_commit COMMAND ${QMP_BUILD_COMMIT_COMMAND} BYPRODUCTS ${QMP_BUILD_COMMIT_SOURCE} VERBATIM)

add_subdirectory(kernels)
add_subdirectory(sim)
add_subdirectory(rl)
add_subdirectory(tools)
if(QMP_BUILD_BENCH)
  find_package(benchmark CONFIG QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  else()
    message(STATUS "qmp: libbenchmark-dev not found, the benchmarks are not built (tools/setup.sh installs it)")
  endif()
endif()
if(BUILD_TESTING)  # after bench/: the `qmp bench` smoke test needs its binaries
  add_subdirectory(tests)
endif()

# ---- the data tree, and install ---------------------------------------------------------------
# One list, <path under share/qmp>=<path in the sources>, used twice: links in the build tree's
# share/qmp (so a built binary finds its data as an installed one does, edits included), and the
# install rules. sim/io/data_path.hpp documents the lookup.
set(QMP_DATA_TREE presets=rl/presets maze=sim/data/maze manipulation=sim/data/manipulation models=sim/data/models tools/plot_report.py=tools/plot_report.py
    tools/sac_pytorch.py=bench/peers/sac_pytorch.py)
foreach(entry IN LISTS QMP_DATA_TREE)
  string(REPLACE "=" ";" pair ${entry})
  list(GET pair 0 dst)
  list(GET pair 1 src)
  get_filename_component(parent ${PROJECT_BINARY_DIR}/share/qmp/${dst} DIRECTORY)
  file(MAKE_DIRECTORY ${parent})
  file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${src} ${PROJECT_BINARY_DIR}/share/qmp/${dst} SYMBOLIC)
  if(IS_DIRECTORY ${PROJECT_SOURCE_DIR}/${src})
    install(DIRECTORY ${src}/ DESTINATION ${QMP_INSTALL_DATADIR}/${dst} COMPONENT runtime)
  else()
    get_filename_component(dst_dir ${QMP_INSTALL_DATADIR}/${dst} DIRECTORY)
    install(PROGRAMS ${src} DESTINATION ${dst_dir} COMPONENT runtime)
  endif()
endforeach()
include(tools/cmake/install.cmake)
