# bench/ mirrors the source tree: one Google Benchmark binary per layer, so that a kernel and
# its peer are timed side by side in one run. Files named *_torch.cpp / *_mujoco.cpp are the
# peers, compiled in only when libtorch / MuJoCo are found.
find_package(benchmark REQUIRED)

function(qmp_layer_bench layer)
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*.cpp)
  list(FILTER srcs EXCLUDE REGEX "_(torch|mujoco)\\.cpp$")
  if(NOT srcs)
    return()
  endif()
  file(GLOB_RECURSE torch_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*_torch.cpp)
  file(GLOB_RECURSE mj_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/*_mujoco.cpp)
  set(target qmp_bench_${layer})
  add_executable(${target} ${srcs} ${CMAKE_CURRENT_SOURCE_DIR}/common/bench_main.cpp
                           ${CMAKE_CURRENT_SOURCE_DIR}/common/peak.cpp)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${target} PRIVATE QMP_BINARY_DIR="${PROJECT_BINARY_DIR}")
  target_link_libraries(${target} PRIVATE ${ARGN} benchmark::benchmark)
  if(QMP_HAVE_TORCH AND torch_srcs)
    target_sources(${target} PRIVATE ${torch_srcs})
    target_link_libraries(${target} PRIVATE ${TORCH_LIBRARIES})
    target_compile_definitions(${target} PRIVATE QMP_HAVE_TORCH=1)
  endif()
  if(QMP_HAVE_MUJOCO AND mj_srcs)
    target_sources(${target} PRIVATE ${mj_srcs})
    target_link_libraries(${target} PRIVATE qmp_mujoco)
  endif()
  set_target_properties(${target} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bench)
endfunction()

qmp_layer_bench(kernels qmp_kernels)
qmp_layer_bench(sim qmp_sim)
qmp_layer_bench(rl qmp_rl)
