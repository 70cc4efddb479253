# A project outside qmp, built against an installed qmp (tests/tools/install_test.sh).
cmake_minimum_required(VERSION 3.25)
project(qmp_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(qmp 0.1 REQUIRED)
add_executable(qmp_consumer main.cpp)
target_link_libraries(qmp_consumer PRIVATE qmp::sim qmp::rl)
