# tests/ mirrors the source tree: one GoogleTest binary per layer. Files named *_mujoco_test.cpp
# compare against MuJoCo and are built only when libmujoco-dev is found.
find_package(GTest REQUIRED)
include(GoogleTest)

function(qmp_layer_tests layer)
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*_test.cpp)
  list(FILTER srcs EXCLUDE REGEX "_mujoco_test\\.cpp$")
  if(NOT srcs)
    return()
  endif()
  add_executable(qmp_test_${layer} ${srcs})
  target_link_libraries(qmp_test_${layer} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main GTest::gmock)
  target_include_directories(qmp_test_${layer} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(qmp_test_${layer} PRIVATE QMP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                        QMP_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(qmp_test_${layer} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

qmp_layer_tests(kernels qmp_kernels)
qmp_layer_tests(sim qmp_sim)
qmp_layer_tests(rl qmp_rl)
qmp_layer_tests(tools qmp_rl)

# `qmp bench --quick` as CI runs it (about a minute; label bench): its own binary, so that the
# tools tests above stay quick.
if(QMP_BUILD_BENCH)
  add_executable(qmp_bench_smoke ${CMAKE_CURRENT_SOURCE_DIR}/tools/bench_smoke.cpp)
  target_link_libraries(qmp_bench_smoke PRIVATE nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
  target_include_directories(qmp_bench_smoke PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(qmp_bench_smoke PRIVATE QMP_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_test(NAME BenchQuickSmoke COMMAND qmp_bench_smoke)
  set_tests_properties(BenchQuickSmoke PROPERTIES TIMEOUT 400 LABELS bench)
endif()

# Fuzz targets, run as ctests labelled fuzz (tests/fuzz/CMakeLists.txt, docs/RELIABILITY.md).
add_subdirectory(fuzz)

if(QMP_HAVE_MUJOCO)
  file(GLOB_RECURSE mj_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_mujoco_test.cpp)
  if(mj_srcs)
    add_executable(qmp_test_mujoco ${mj_srcs})
    target_link_libraries(qmp_test_mujoco PRIVATE qmp_sim qmp_mujoco GTest::gtest GTest::gtest_main)
    target_compile_definitions(qmp_test_mujoco PRIVATE QMP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    gtest_discover_tests(qmp_test_mujoco DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
  endif()
endif()

# The report's statistics against scipy/numpy, and the figures script on a synthetic report
# (Debian's /usr/bin/python3 with python3-scipy and python3-matplotlib; tools/setup.sh).
add_test(NAME ReportScipyCheck COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/report_scipy_check.py $<TARGET_FILE:qmp>)
add_test(NAME PlotReportSmoke COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/plot_report_smoke.py)
set_tests_properties(ReportScipyCheck PlotReportSmoke PROPERTIES TIMEOUT 300)

# A hostile user at the command line: random command lines of hostile values and damaged run
# directories against the built binary; no crash, no hang, one error line (labelled fuzz).
add_test(NAME CliProbe COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_probe.py $<TARGET_FILE:qmp>
                               --seconds 60 --timeout 60 --seed 1)
set_tests_properties(CliProbe PROPERTIES TIMEOUT 400 LABELS fuzz)

# qmp sweep under Open MPI's launcher: ranks share cells through the run directories' locks, so
# qmp links no MPI; the test needs only mpirun (openmpi-bin, tools/setup.sh).
find_program(QMP_MPIRUN mpirun)
if(QMP_MPIRUN)
  add_test(NAME SweepMpirun COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/sweep_mpirun.sh $<TARGET_FILE:qmp>)
  set_tests_properties(SweepMpirun PROPERTIES TIMEOUT 300 LABELS mpi)
else()
  message(STATUS "mpirun not found: the 2-rank sweep test is skipped (tools/setup.sh installs openmpi-bin)")
endif()
