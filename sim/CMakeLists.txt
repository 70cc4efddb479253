# sim/: batched environments and the engines under them. Knows kernels/.
file(GLOB_RECURSE QMP_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(qmp_sim STATIC ${QMP_SIM_SOURCES} ${PROJECT_SOURCE_DIR}/sim/batch.hpp)
target_link_libraries(qmp_sim PUBLIC qmp_kernels box2d::box2d PkgConfig::TOMLPP fmt::fmt)
if(TARGET PkgConfig::PUGIXML)
  target_link_libraries(qmp_sim PUBLIC PkgConfig::PUGIXML)
else()
  target_link_libraries(qmp_sim PUBLIC pugixml::pugixml)
endif()
# Data files (maze layouts, MJCF models) are found relative to the source tree by default.
target_compile_definitions(qmp_sim PUBLIC QMP_DATA_DIR="${PROJECT_SOURCE_DIR}/sim/data")
