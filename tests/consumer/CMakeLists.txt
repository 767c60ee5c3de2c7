# A project using the installed dmap library (tests/consumer_test.sh builds it).
cmake_minimum_required(VERSION 3.24)
project(dmap_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(dmap 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE dmap::core dmap::vdbio dmap::render)
