# tools/python: the `qmp` Python package (Gymnasium-style batched envs, the experts, the trainer)
# over a pybind11 module. Built when pybind11 (Debian's pybind11-dev) and the Python headers for
# QMP_PYTHON_EXECUTABLE are found. The build tree holds an importable package:
#   PYTHONPATH=build/release/python /usr/bin/python3 -c "import qmp"
# Debian's numpy/pytest import only in Debian's own interpreter, so that is the default.
set(QMP_PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter the qmp module is built and tested for")
set(QMP_PYTHON_INSTALL_DIR "lib/python3/dist-packages" CACHE STRING
    "Where `cmake --install` puts the qmp Python package, relative to the prefix (Debian's layout)")

set(QMP_HAVE_PYTHON OFF PARENT_SCOPE)
# An ASan-instrumented module needs the ASan runtime loaded before the interpreter starts
# (LD_PRELOAD), and CPython's own allocations then drown the leak report: the sanitize preset
# does not build the module, and its tests say so (tests/CMakeLists.txt).
if(QMP_SANITIZE)
  message(STATUS "qmp: python module not built under QMP_SANITIZE")
  return()
endif()
if(NOT EXISTS "${QMP_PYTHON_EXECUTABLE}")
  message(STATUS "qmp: python module not built: ${QMP_PYTHON_EXECUTABLE} not found (set QMP_PYTHON_EXECUTABLE)")
  return()
endif()
set(Python3_EXECUTABLE "${QMP_PYTHON_EXECUTABLE}")
find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
if(Python3_FOUND)
  # With Python3 found first, pybind11's config uses it (FindPython mode), not its own search.
  find_package(pybind11 CONFIG QUIET)
endif()
if(NOT Python3_FOUND OR NOT pybind11_FOUND)
  message(STATUS "qmp: python module not built: needs pybind11-dev and the headers of ${QMP_PYTHON_EXECUTABLE} (tools/setup.sh)")
  return()
endif()
set(QMP_HAVE_PYTHON ON PARENT_SCOPE)
message(STATUS "qmp: python module for ${Python3_EXECUTABLE} (${Python3_VERSION})")

# The static libraries go into a shared module, so they are compiled position-independent.
# -fno-semantic-interposition keeps their code as a PIE build's (GCC may still inline and
# call their global functions directly), so the CLI and benchmarks are not slowed.
set_target_properties(qmp_kernels qmp_sim qmp_rl PROPERTIES POSITION_INDEPENDENT_CODE ON)
foreach(t qmp_kernels qmp_sim qmp_rl)
  get_target_property(type ${t} TYPE)
  if(NOT type STREQUAL "INTERFACE_LIBRARY")
    target_compile_options(${t} PRIVATE -fno-semantic-interposition)
  endif()
endforeach()

set(QMP_PYTHON_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/qmp)
# No LTO: pybind11 would add -flto, which here covers module.cpp alone (qmp's libraries are not
# LTO objects) and prints "lto-wrapper: warning: using serial compilation" at every build.
set(CMAKE_INTERPROCEDURAL_OPTIMIZATION OFF)
pybind11_add_module(qmp_python MODULE module.cpp)
target_link_libraries(qmp_python PRIVATE qmp_rl qmp_sim qmp_kernels qmp_options)
target_include_directories(qmp_python PRIVATE ${PROJECT_SOURCE_DIR})
set_target_properties(qmp_python PROPERTIES OUTPUT_NAME _qmp LIBRARY_OUTPUT_DIRECTORY ${QMP_PYTHON_PACKAGE_DIR})
# The pure-Python part of the package beside the module, so the build tree is importable.
file(GLOB QMP_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/qmp/*.py)
foreach(src ${QMP_PYTHON_SOURCES})
  get_filename_component(name ${src} NAME)
  add_custom_command(TARGET qmp_python POST_BUILD
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${QMP_PYTHON_PACKAGE_DIR}/${name})
endforeach()

install(TARGETS qmp_python LIBRARY DESTINATION ${QMP_PYTHON_INSTALL_DIR}/qmp COMPONENT python)
install(FILES ${QMP_PYTHON_SOURCES} DESTINATION ${QMP_PYTHON_INSTALL_DIR}/qmp COMPONENT python)
