# kernels/: dense math on spans and maps. Knows nothing above it.
file(GLOB_RECURSE QMP_KERNEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)

# The per-ISA product kernels get their own flags, so that one binary (native or portable)
# carries every path and picks one at run time from cpuid (kernels/gemm_backend.cpp). Nothing
# outside these files is compiled for an ISA the build machine's -march does not imply.
include(CheckCXXCompilerFlag)
# -Wno-maybe-uninitialized: GCC 12 false positives inside avx512fintrin.h (GCC PR 105593).
set(QMP_AVX512_FLAGS -mavx512f -mavx512bw -mavx512dq -mavx512vl -mfma -Wno-maybe-uninitialized)
check_cxx_compiler_flag("-mavx512bf16" QMP_CXX_HAS_AVX512BF16)
check_cxx_compiler_flag("-mamx-tile -mamx-bf16" QMP_CXX_HAS_AMX)
if(NOT QMP_CXX_HAS_AVX512BF16 OR NOT QMP_CXX_HAS_AMX)
  message(FATAL_ERROR "qmp needs a compiler with -mavx512bf16 and -mamx-tile/-mamx-bf16 (GCC >= 11)")
endif()
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/gemm_avx512.cpp ${CMAKE_CURRENT_SOURCE_DIR}/gemm_small.cpp
                            PROPERTIES COMPILE_OPTIONS "${QMP_AVX512_FLAGS}")
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/gemm_bf16.cpp PROPERTIES
                            COMPILE_OPTIONS "${QMP_AVX512_FLAGS};-mavx512bf16")
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/gemm_amx_emulated.cpp PROPERTIES
                            COMPILE_OPTIONS "${QMP_AVX512_FLAGS};-mavx512bf16")
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/gemm_amx.cpp PROPERTIES
                            COMPILE_OPTIONS "${QMP_AVX512_FLAGS};-mavx512bf16;-mamx-tile;-mamx-bf16")

add_library(qmp_kernels STATIC ${QMP_KERNEL_SOURCES})
# Headers are included as "kernels/...", "sim/...", "rl/..."; installed under include/qmp.
target_include_directories(qmp_kernels PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/qmp>)
set_target_properties(qmp_kernels PROPERTIES EXPORT_NAME kernels)
target_link_libraries(qmp_kernels PUBLIC qmp_options)
