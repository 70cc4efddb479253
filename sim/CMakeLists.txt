# sim/: batched environments and the engines under them. Knows kernels/.
file(GLOB_RECURSE QMP_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
# Files named *_mujoco.cpp compare against MuJoCo: they make qmp_sim_mujoco, built only with it.
set(QMP_SIM_MUJOCO_SOURCES ${QMP_SIM_SOURCES})
list(FILTER QMP_SIM_SOURCES EXCLUDE REGEX "_mujoco\\.cpp$")
list(FILTER QMP_SIM_MUJOCO_SOURCES INCLUDE REGEX "_mujoco\\.cpp$")
add_library(qmp_sim STATIC ${QMP_SIM_SOURCES} ${PROJECT_SOURCE_DIR}/sim/batch.hpp)
target_link_libraries(qmp_sim PUBLIC qmp_kernels box2d::box2d ${QMP_TOML_TARGET} ${QMP_PUGIXML_TARGET} fmt::fmt
                              PRIVATE ${CMAKE_DL_LIBS})
set_target_properties(qmp_sim PROPERTIES EXPORT_NAME sim)
# Data files (maze layouts, MJCF models, presets) are found at run time by sim/io/data_path.hpp.

if(QMP_HAVE_MUJOCO AND QMP_SIM_MUJOCO_SOURCES)
  add_library(qmp_sim_mujoco STATIC ${QMP_SIM_MUJOCO_SOURCES})
  target_link_libraries(qmp_sim_mujoco PUBLIC qmp_sim qmp_mujoco)
  target_include_directories(qmp_sim_mujoco PUBLIC ${PROJECT_SOURCE_DIR})
endif()
