# tests/ mirrors the source tree: one GoogleTest binary per layer. Files named *_mujoco_test.cpp
# compare against MuJoCo and are built only when libmujoco-dev is found.
# Labels pick subsets (ctest -L / -LE): slow (more than ~5 s each in release), mujoco, python
# (Debian's /usr/bin/python3 scripts), fuzz, mpi, install; torch is reserved for tests against
# libtorch (none yet: it is a benchmark peer only).
find_package(GTest REQUIRED)
include(GoogleTest)

# The GoogleTest cases labelled slow, as one gtest filter; every layer's binary is discovered
# twice, once with this filter (LABELS slow) and once with its negation.
set(QMP_SLOW_GTESTS
    MazeDeterminism.SameHashOnOneAndTwoThreadsAfter10000Steps MazeWalls.NoCrossingInAMillionFullForceSteps
    MazeExpert.SolvesAllTenTasksFromManySeeds MazeRandom.FloorIsMeasured
    Trainer.EveryMethodCompletesOnThePointTask Trainer.EveryMethodCompletesOnTheReacher
    SacLearns.SolvesPointReachingWhereRandomDoesNot StratifiedBootstrap.CoverageOfMeanAndIqmOnAKnownDistribution
    TrainCli.TrainsSeedsAndReports)
list(TRANSFORM QMP_SLOW_GTESTS REPLACE "^(.+)$" "*\\1*")  # also their parameterised instances (Frames/...)
list(JOIN QMP_SLOW_GTESTS ":" QMP_SLOW_FILTER)

function(qmp_discover target)
  cmake_parse_arguments(D "" "" "LABELS" ${ARGN})
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 TEST_FILTER "-${QMP_SLOW_FILTER}"
                       PROPERTIES TIMEOUT 600 LABELS "${D_LABELS}")
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 TEST_FILTER "${QMP_SLOW_FILTER}"
                       PROPERTIES TIMEOUT 600 LABELS "slow;${D_LABELS}")
endfunction()

function(qmp_layer_tests layer)
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*_test.cpp)
  list(FILTER srcs EXCLUDE REGEX "_mujoco_test\\.cpp$")
  if(NOT srcs)
    return()
  endif()
  add_executable(qmp_test_${layer} ${srcs})
  target_link_libraries(qmp_test_${layer} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main GTest::gmock)
  target_include_directories(qmp_test_${layer} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # QMP_SOURCE_DIR: the tests' own inputs; QMP_BINARY_DIR: scratch files; QMP_BINARY: the CLI,
  # a dependency of every layer's tests so that no CLI test ever finds it missing.
  target_compile_definitions(qmp_test_${layer} PRIVATE QMP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                        QMP_BINARY_DIR="${PROJECT_BINARY_DIR}"
                                                        QMP_BINARY="$<TARGET_FILE:qmp>")
  add_dependencies(qmp_test_${layer} qmp)
  qmp_discover(qmp_test_${layer})
endfunction()

qmp_layer_tests(kernels qmp_kernels)
qmp_layer_tests(sim qmp_sim)
qmp_layer_tests(rl qmp_rl)
qmp_layer_tests(tools qmp_rl)
# Whether the qmp binary has `model check` (tests/tools/model_cli_test.cpp).
if(TARGET qmp_sim_mujoco)
  target_compile_definitions(qmp_test_tools PRIVATE QMP_CLI_WITH_MUJOCO=1)
else()
  target_compile_definitions(qmp_test_tools PRIVATE QMP_CLI_WITH_MUJOCO=0)
endif()

# `qmp bench --quick` as CI runs it (about a minute; label bench): its own binary, so that the
# tools tests above stay quick.
if(TARGET qmp_bench_sim AND TARGET qmp_bench_rl)
  add_executable(qmp_bench_smoke ${CMAKE_CURRENT_SOURCE_DIR}/tools/bench_smoke.cpp)
  target_link_libraries(qmp_bench_smoke PRIVATE nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main)
  target_include_directories(qmp_bench_smoke PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(qmp_bench_smoke PRIVATE QMP_BINARY_DIR="${PROJECT_BINARY_DIR}" QMP_BINARY="$<TARGET_FILE:qmp>")
  add_dependencies(qmp_bench_smoke qmp qmp_bench_sim qmp_bench_rl)
  add_test(NAME BenchQuickSmoke COMMAND qmp_bench_smoke)
  set_tests_properties(BenchQuickSmoke PROPERTIES TIMEOUT 400 LABELS bench)
else()
  message(STATUS "qmp: the benchmarks are not built, so the `qmp bench` smoke test is skipped")
endif()

# Fuzz targets, run as ctests labelled fuzz (tests/fuzz/CMakeLists.txt, docs/RELIABILITY.md).
add_subdirectory(fuzz)

if(QMP_HAVE_MUJOCO)
  file(GLOB_RECURSE mj_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_mujoco_test.cpp)
  if(mj_srcs)
    add_executable(qmp_test_mujoco ${mj_srcs})
    target_link_libraries(qmp_test_mujoco PRIVATE qmp_sim_mujoco qmp_sim qmp_mujoco GTest::gtest GTest::gtest_main)
    target_include_directories(qmp_test_mujoco PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
    target_compile_definitions(qmp_test_mujoco PRIVATE QMP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                                       QMP_BINARY_DIR="${PROJECT_BINARY_DIR}"
                                                       QMP_BINARY="$<TARGET_FILE:qmp>")
    add_dependencies(qmp_test_mujoco qmp)
    qmp_discover(qmp_test_mujoco LABELS mujoco)
  endif()
endif()

# The report's statistics against scipy/numpy, and the figures script on a synthetic report
# (Debian's /usr/bin/python3 with python3-scipy and python3-matplotlib; tools/setup.sh).
add_test(NAME ReportScipyCheck COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/report_scipy_check.py $<TARGET_FILE:qmp>)
add_test(NAME PlotReportSmoke COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/plot_report_smoke.py)
# tools/rollout_summary.py against the `qmp eval --json` of the evaluation it summarises.
add_test(NAME RolloutSummaryCheck COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/rollout_summary_check.py $<TARGET_FILE:qmp>)
set_tests_properties(ReportScipyCheck PlotReportSmoke RolloutSummaryCheck PROPERTIES TIMEOUT 300 LABELS python)
set_tests_properties(PlotReportSmoke PROPERTIES LABELS "python;slow")

# A hostile user at the command line: random command lines of hostile values and damaged run
# directories against the built binary; no crash, no hang, one error line (labelled fuzz).
add_test(NAME CliProbe COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/cli_probe.py $<TARGET_FILE:qmp>
                               --seconds 60 --timeout 60 --seed 1)
set_tests_properties(CliProbe PROPERTIES TIMEOUT 400 LABELS "fuzz;python;slow")

# qmp sweep under Open MPI's launcher: ranks share cells through the run directories' locks, so
# qmp links no MPI; the test needs only mpirun (openmpi-bin, tools/setup.sh).
find_program(QMP_MPIRUN mpirun)
if(QMP_MPIRUN)
  add_test(NAME SweepMpirun COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/sweep_mpirun.sh $<TARGET_FILE:qmp>)
  set_tests_properties(SweepMpirun PROPERTIES TIMEOUT 300 LABELS mpi)
else()
  message(STATUS "mpirun not found: the 2-rank sweep test is skipped (tools/setup.sh installs openmpi-bin)")
endif()

# The build's commit name (tools/cmake/build_commit.cmake) on a scratch git repository.
find_program(QMP_GIT git)
if(QMP_GIT)
  add_test(NAME BuildCommitName COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/build_commit_test.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(BuildCommitName PROPERTIES TIMEOUT 60)
else()
  message(STATUS "git not found: the build-commit test is skipped")
endif()

# Installed as a user would: `cmake --install` into a temporary prefix, then `qmp eval` and a
# short `qmp train` from an unrelated directory with no QMP_* variable set, and a program built
# against the installed CMake package (find_package(qmp)). Then the .deb: its contents, its
# declared dependencies, and an extraction into a temporary root that runs (no system install).
add_test(NAME InstallRelocated COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/install_test.sh
                                       ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(InstallRelocated PROPERTIES TIMEOUT 300 LABELS install)
find_program(QMP_DPKG_DEB dpkg-deb)
if(QMP_DPKG_DEB)
  add_test(NAME DebPackage COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/deb_test.sh ${PROJECT_BINARY_DIR})
  # cpack builds the tree before it packages (its preinstall step): after a commit that relinks
  # qmp (the build-commit name), so other tests must not be running qmp meanwhile.
  set_tests_properties(DebPackage PROPERTIES TIMEOUT 300 LABELS "install;slow" RUN_SERIAL TRUE)
else()
  message(STATUS "dpkg-deb not found: the .deb test is skipped (it is part of Debian's dpkg)")
endif()

# The Python package (tools/python) with Debian's /usr/bin/python3 and python3-pytest, one ctest
# per test file, labelled python. QMP_BINARY: the CLI its experts are compared against.
file(GLOB QMP_PYTHON_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/python/test_*.py)
foreach(test_file ${QMP_PYTHON_TESTS})
  get_filename_component(stem ${test_file} NAME_WE)
  set(name Python.${stem})
  if(QMP_HAVE_PYTHON)
    add_test(NAME ${name} COMMAND ${QMP_PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${test_file})
    set_tests_properties(${name} PROPERTIES TIMEOUT 600 ENVIRONMENT
                         "PYTHONPATH=${PROJECT_BINARY_DIR}/python;QMP_BINARY=$<TARGET_FILE:qmp>")
  else()
    # Reported as skipped, with the reason, rather than left out.
    if(QMP_SANITIZE)
      set(why "the sanitize preset does not build the Python module (an ASan module needs the ASan runtime preloaded into python)")
    else()
      set(why "the Python module was not built: needs pybind11-dev and ${QMP_PYTHON_EXECUTABLE} (tools/setup.sh)")
    endif()
    add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} -E echo "skipped: ${why}")
    set_tests_properties(${name} PROPERTIES SKIP_REGULAR_EXPRESSION "skipped: ")
  endif()
  set_tests_properties(${name} PROPERTIES LABELS python)
endforeach()
