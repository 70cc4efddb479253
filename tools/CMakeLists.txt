# tools/: the qmp command-line binary (one file per subcommand) and scripts.
file(GLOB QMP_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/qmp/*.cpp)
add_executable(qmp ${QMP_CLI_SOURCES})
target_link_libraries(qmp PRIVATE qmp_rl qmp_sim qmp_kernels CLI11::CLI11 nlohmann_json::nlohmann_json fmt::fmt)
target_include_directories(qmp PRIVATE ${PROJECT_SOURCE_DIR})
# `qmp model check` compares against MuJoCo when the build has it (QMP_HAVE_MUJOCO).
if(TARGET qmp_sim_mujoco)
  target_link_libraries(qmp PRIVATE qmp_sim_mujoco)
endif()
target_compile_definitions(qmp PRIVATE QMP_VERSION_STRING="${PROJECT_VERSION}")
set_target_properties(qmp PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
# `qmp profile --perf` says whether perf's call graphs can walk this build's frames.
if(QMP_FRAME_POINTERS)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/qmp/profile.cpp PROPERTIES
                              COMPILE_DEFINITIONS QMP_FRAME_POINTERS_BUILD=1)
endif()

# The Python package (pybind11), when pybind11-dev is found.
add_subdirectory(python)
set(QMP_HAVE_PYTHON ${QMP_HAVE_PYTHON} PARENT_SCOPE)
