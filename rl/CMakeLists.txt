# rl/: networks, replay, SAC, gates, trainer. Knows kernels/ and sim/ (through sim/batch.hpp).
file(GLOB_RECURSE QMP_RL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(QMP_RL_SOURCES)
  add_library(qmp_rl STATIC ${QMP_RL_SOURCES})
  target_link_libraries(qmp_rl PUBLIC qmp_sim qmp_kernels nlohmann_json::nlohmann_json ${QMP_TOML_TARGET} fmt::fmt)
  target_link_libraries(qmp_rl PRIVATE PkgConfig::XXHASH)
else()
  add_library(qmp_rl INTERFACE)
  target_link_libraries(qmp_rl INTERFACE qmp_sim qmp_kernels nlohmann_json::nlohmann_json ${QMP_TOML_TARGET} fmt::fmt)
endif()
set_target_properties(qmp_rl PROPERTIES EXPORT_NAME rl)
# summary.json names the build's commit (root CMakeLists.txt).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/trainer/trainer.cpp PROPERTIES
                            COMPILE_DEFINITIONS QMP_BUILD_COMMIT="${QMP_BUILD_COMMIT}")
