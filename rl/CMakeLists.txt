# rl/: networks, replay, SAC, gates, trainer. Knows kernels/ and sim/ (through sim/batch.hpp).
file(GLOB_RECURSE QMP_RL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# With build_commit(), the source generated at every build (root CMakeLists.txt).
add_library(qmp_rl STATIC ${QMP_RL_SOURCES} ${QMP_BUILD_COMMIT_SOURCE})
add_dependencies(qmp_rl qmp_build_commit)
target_link_libraries(qmp_rl PUBLIC qmp_sim qmp_kernels nlohmann_json::nlohmann_json ${QMP_TOML_TARGET} fmt::fmt)
target_link_libraries(qmp_rl PRIVATE PkgConfig::XXHASH)
set_target_properties(qmp_rl PROPERTIES EXPORT_NAME rl)
