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
option(DMAP_PGO "Optimise the renderer and the grid readers with the committed profile in pgo/ (GCC only; pgo/README.md)" ON)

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

# Profile-guided optimisation from the committed profile (pgo/README.md): each
# listed source of `target` gets -fprofile-use, its .gcda copied next to its
# object file, where GCC looks. Skipped for sanitizer builds, other compilers and
# other GCC versions than the one that wrote the profile (its format and counts
# are GCC's own). A function changed since the training keeps its code, without
# the profile (-Wno-coverage-mismatch, which also quiets "source locations have
# changed" in a checkout at another path: edge counts do not depend on it);
# untrained code is optimised as usual (-fprofile-partial-training). Edge counts
# only (-fno-profile-values, in training too): value profiles gained nothing
# measurable. A checkout at another path prints a few "Missing counts for called
# function" notes for lambdas handed to TBB (GCC hashes the source path into
# local functions' ids); the hot code's counts match (pgo/README.md).
set(DMAP_PGO_ACTIVE OFF)
if(DMAP_PGO AND NOT DMAP_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND EXISTS ${CMAKE_SOURCE_DIR}/pgo/gcc-version)
  file(READ ${CMAKE_SOURCE_DIR}/pgo/gcc-version DMAP_PGO_GCC)
  string(STRIP "${DMAP_PGO_GCC}" DMAP_PGO_GCC)
  if(DMAP_PGO_GCC VERSION_EQUAL CMAKE_CXX_COMPILER_VERSION)
    set(DMAP_PGO_ACTIVE ON)
  else()
    message(STATUS "dmap: the profile in pgo/ is from GCC ${DMAP_PGO_GCC}, not ${CMAKE_CXX_COMPILER_VERSION}: built without it")
  endif()
endif()
function(dmap_pgo target)
  if(NOT DMAP_PGO_ACTIVE)
    return()
  endif()
  foreach(src ${ARGN})
    get_filename_component(name ${src} NAME)
    set(profile ${CMAKE_SOURCE_DIR}/pgo/${target}/${name}.gcda)
    if(EXISTS ${profile})
      set(copy ${CMAKE_CURRENT_BINARY_DIR}/CMakeFiles/${target}.dir/${name}.gcda)
      configure_file(${profile} ${copy} COPYONLY)
      set_source_files_properties(${src} PROPERTIES OBJECT_DEPENDS ${copy}
        COMPILE_OPTIONS "-fprofile-use;-fno-profile-values;-fprofile-partial-training;-Wno-missing-profile;-Wno-coverage-mismatch")
    endif()
  endforeach()
endfunction()

add_subdirectory(core)
add_subdirectory(vdbio)
add_subdirectory(render)
add_subdirectory(cli)

if(DMAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
