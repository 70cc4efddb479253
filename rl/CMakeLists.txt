# rl/: networks, replay, SAC, gates, trainer. Knows kernels/ and sim/ (through sim/batch.hpp).
file(GLOB_RECURSE QMP_RL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(QMP_RL_SOURCES)
  add_library(qmp_rl STATIC ${QMP_RL_SOURCES})
  target_link_libraries(qmp_rl PUBLIC qmp_sim qmp_kernels nlohmann_json::nlohmann_json PkgConfig::TOMLPP fmt::fmt)
else()
  add_library(qmp_rl INTERFACE)
  target_link_libraries(qmp_rl INTERFACE qmp_sim qmp_kernels nlohmann_json::nlohmann_json PkgConfig::TOMLPP fmt::fmt)
endif()
