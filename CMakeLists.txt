cmake_minimum_required(VERSION 3.20)
project(dmap VERSION 0.1.0 LANGUAGES CXX)

# dmap: sparse narrow-band distance maps (OpenVDB level sets) and their renderer.
# Targets, one per folder, dependencies one way: core <- vdbio <- render <- cli.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(DMAP_BUILD_TESTS "Build the doctest suite" ON)
option(DMAP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(DMAP_USE_CCACHE "Use ccache when it is installed" ON)

if(DMAP_USE_CCACHE)
  find_program(DMAP_CCACHE ccache)
  if(DMAP_CCACHE)
    set(CMAKE_CXX_COMPILER_LAUNCHER ${DMAP_CCACHE})
  endif()
endif()

list(APPEND CMAKE_MODULE_PATH /usr/lib/x86_64-linux-gnu/cmake/OpenVDB /usr/lib/cmake/OpenVDB)
find_package(TBB REQUIRED)
find_package(OpenVDB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(OpenEXR REQUIRED)
find_package(PNG REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(ZLIB REQUIRED)

# Warnings and sanitizer flags live on an INTERFACE target every dmap target links.
add_library(dmap_options INTERFACE)
target_compile_options(dmap_options INTERFACE -Wall -Wextra -Wno-deprecated-declarations)
target_compile_definitions(dmap_options INTERFACE DMAP_VERSION="${PROJECT_VERSION}")
if(DMAP_SANITIZE)
  target_compile_options(dmap_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
  target_link_options(dmap_options INTERFACE -fsanitize=address,undefined)
endif()

# FindOpenVDB turns BUILD_SHARED_LIBS on; dmap's own libraries are static (each
# folder says STATIC) and the program links only the system libraries it uses, so
# start-up does not bind symbols it never calls.
target_link_options(dmap_options INTERFACE -Wl,--as-needed)

add_subdirectory(core)
add_subdirectory(vdbio)
add_subdirectory(render)
add_subdirectory(cli)

if(DMAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
