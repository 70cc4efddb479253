# kernels/: dense math on spans and maps. Knows nothing above it.
file(GLOB_RECURSE QMP_KERNEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(qmp_kernels STATIC ${QMP_KERNEL_SOURCES})
target_include_directories(qmp_kernels PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(qmp_kernels PUBLIC qmp_options)
