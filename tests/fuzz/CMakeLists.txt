# Fuzz targets under the deterministic driver (driver/fuzz_driver.cpp; docs/RELIABILITY.md).
# A target <name> is: <name>_fuzz.cpp (the libFuzzer entry point), its seed corpus in
# corpus/<name>/, optionally dict/<name>.dict and regressions/<name>/ (inputs that once
# crashed: they run first, every time), and one qmp_fuzz_target(<name> <libraries>) line below.
# Each becomes the ctest fuzz_<name>, labelled fuzz: the corpus once, then QMP_FUZZ_RUNS mutants.
set(QMP_FUZZ_RUNS 100000 CACHE STRING "Mutants per fuzz target per ctest run")
set(QMP_FUZZ_SEED 1 CACHE STRING "Seed of the fuzz drivers (a failure reproduces with the same seed)")
set(QMP_FUZZ_CRASH_DIR ${PROJECT_BINARY_DIR}/fuzz-crashes)
file(MAKE_DIRECTORY ${QMP_FUZZ_CRASH_DIR})

add_library(qmp_fuzz_driver STATIC driver/fuzz_driver.cpp)
target_link_libraries(qmp_fuzz_driver PUBLIC qmp_options)
# tests/fuzz for driver/, tests/ for common/ (helpers shared with the unit tests).
target_include_directories(qmp_fuzz_driver PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)

# qmp_fuzz_target(<name> <libraries>... [ARGS <driver options>...])
function(qmp_fuzz_target name)
  cmake_parse_arguments(F "" "" "ARGS" ${ARGN})
  set(dir ${CMAKE_CURRENT_SOURCE_DIR})
  add_executable(qmp_fuzz_${name} ${dir}/${name}_fuzz.cpp)
  target_link_libraries(qmp_fuzz_${name} PRIVATE qmp_fuzz_driver ${F_UNPARSED_ARGUMENTS})
  set(args --corpus ${dir}/corpus/${name} --runs ${QMP_FUZZ_RUNS} --seed ${QMP_FUZZ_SEED} --crash-dir ${QMP_FUZZ_CRASH_DIR})
  if(EXISTS ${dir}/regressions/${name})
    list(PREPEND args --corpus ${dir}/regressions/${name})
  endif()
  if(EXISTS ${dir}/dict/${name}.dict)
    list(APPEND args --dict ${dir}/dict/${name}.dict)
  endif()
  list(APPEND args ${F_ARGS})
  add_test(NAME fuzz_${name} COMMAND qmp_fuzz_${name} ${args})
  # Under ASan the same mutants take several times longer (fuzz_report: about 140 s of CPU
  # alone, 300 s beside a loaded machine's other work), so the bound grows with the build.
  if(QMP_SANITIZE)
    set(timeout 900)
  else()
    set(timeout 300)
  endif()
  set_tests_properties(fuzz_${name} PROPERTIES LABELS fuzz TIMEOUT ${timeout})
endfunction()

qmp_fuzz_target(mjcf qmp_sim)
qmp_fuzz_target(maze qmp_sim)
qmp_fuzz_target(config qmp_rl)
# A checkpoint is binary and a few tens of KiB: a longer input limit than the text formats'.
qmp_fuzz_target(checkpoint qmp_rl ARGS --max-len 262144)
qmp_fuzz_target(report qmp_rl)
