cmake_minimum_required(VERSION 3.24)
project(dmap VERSION 0.1.0 LANGUAGES CXX)

# dmap: sparse narrow-band distance maps (OpenVDB level sets) and their renderer.
# One static library per concept (dmap_component below), dependencies one way:
#   core/base <- core/grid, core/analytic <- core/scene          (no libopenvdb)
#   core/levelset <- core/mesh <- core/mask                      (OpenVDB)
#   render <- core/scene, core/grid                              (no libopenvdb)
#   vdbio <- core/...;  cli <- everything (the dmap program)
# docs/sources.md maps every file.

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DMAP_BUILD_TESTS "Build the doctest suites" ON)
option(DMAP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(DMAP_USE_CCACHE "Use ccache when it is installed" ON)
option(DMAP_FUZZ "Build the readers' libFuzzer targets in fuzz/ (clang++ only; .ci/fuzz)" OFF)

if(DMAP_USE_CCACHE)
  find_program(DMAP_CCACHE ccache)
  if(DMAP_CCACHE)
    set(CMAKE_CXX_COMPILER_LAUNCHER ${DMAP_CCACHE})
  endif()
endif()

# Packages. OpenEXR and TBB from their CMake configs; OpenVDB from the Find module
# it installs beside its libraries; NIfTI from cmake/FindNIFTI.cmake.
list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
find_package(OpenEXR 3 CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_path(DMAP_OPENVDB_MODULE_DIR FindOpenVDB.cmake
  PATH_SUFFIXES lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB lib/cmake/OpenVDB lib64/cmake/OpenVDB share/OpenVDB/cmake)
if(NOT DMAP_OPENVDB_MODULE_DIR)
  message(FATAL_ERROR "dmap: FindOpenVDB.cmake not found; install OpenVDB (Debian: libopenvdb-dev) or set DMAP_OPENVDB_MODULE_DIR")
endif()
list(APPEND CMAKE_MODULE_PATH ${DMAP_OPENVDB_MODULE_DIR})
find_package(OpenVDB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PNG REQUIRED)
find_package(OpenMesh REQUIRED)
find_package(ZLIB REQUIRED)
find_package(NIFTI REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
pkg_check_modules(BLOSC REQUIRED IMPORTED_TARGET blosc)

# Warnings and sanitizer flags live on an INTERFACE target every dmap target links.
add_library(dmap_options INTERFACE)
target_compile_options(dmap_options INTERFACE $<BUILD_INTERFACE:-Wall -Wextra -Wno-deprecated-declarations>)
target_compile_definitions(dmap_options INTERFACE DMAP_VERSION="${PROJECT_VERSION}")
if(DMAP_SANITIZE)
  target_compile_options(dmap_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined)
  target_link_options(dmap_options INTERFACE -fsanitize=address,undefined)
endif()
# The program links only the shared libraries it calls.
target_link_options(dmap_options INTERFACE -Wl,--as-needed)

# dmap_component(NAME FOLDER [SOURCES ...] [DEPENDS targets] [LINKS targets] [PRIVATE_LINKS targets])
# A static library of FOLDER's .cpp files. Its headers are included as
# "FOLDER/x.h" through an include folder holding FOLDER alone (a symbolic link),
# handed on to the targets that depend on it: including a header of a folder the
# target does not depend on is a compile error ("No such file").
function(dmap_component name folder)
  cmake_parse_arguments(C "" "" "SOURCES;DEPENDS;LINKS;PRIVATE_LINKS" ${ARGN})
  if(NOT C_SOURCES)
    file(GLOB C_SOURCES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/${folder}/*.cpp)
  endif()
  add_library(${name} STATIC ${C_SOURCES})
  add_library(dmap::${name} ALIAS ${name})
  set(view ${PROJECT_BINARY_DIR}/include-views/${name})
  get_filename_component(parent ${view}/${folder} DIRECTORY)
  file(MAKE_DIRECTORY ${parent})
  file(CREATE_LINK ${PROJECT_SOURCE_DIR}/${folder} ${view}/${folder} SYMBOLIC)
  target_include_directories(${name} PUBLIC $<BUILD_INTERFACE:${view}> $<INSTALL_INTERFACE:include/dmap>)
  target_link_libraries(${name} PUBLIC dmap_options ${C_DEPENDS} ${C_LINKS} PRIVATE ${C_PRIVATE_LINKS})
  set_property(GLOBAL APPEND PROPERTY DMAP_COMPONENTS ${name})
  if(NOT name STREQUAL "dmap_cli") # the program's own code is not part of the library
    install(DIRECTORY ${PROJECT_SOURCE_DIR}/${folder}/ DESTINATION include/dmap/${folder} FILES_MATCHING PATTERN "*.h")
  endif()
endfunction()

add_subdirectory(core)
add_subdirectory(render)
add_subdirectory(vdbio)
add_subdirectory(cli)

# The installed library (docs/library.md): the static libraries and their headers
# under include/dmap, dmap::core, dmap::vdbio and dmap::render for
# find_package(dmap), and a pkg-config file.
add_library(dmap_core_all INTERFACE)
target_link_libraries(dmap_core_all INTERFACE dmap_base dmap_grid dmap_analytic dmap_scene dmap_levelset dmap_mesh dmap_mask)
set_target_properties(dmap_core_all PROPERTIES EXPORT_NAME core)
set_target_properties(dmap_vdbio PROPERTIES EXPORT_NAME vdbio)
set_target_properties(dmap_render PROPERTIES EXPORT_NAME render)
get_property(DMAP_INSTALLED GLOBAL PROPERTY DMAP_COMPONENTS)
list(REMOVE_ITEM DMAP_INSTALLED dmap_cli)
install(TARGETS ${DMAP_INSTALLED} dmap_core_all dmap_options EXPORT dmapTargets
  ARCHIVE DESTINATION lib INCLUDES DESTINATION include/dmap)
install(EXPORT dmapTargets NAMESPACE dmap:: DESTINATION lib/cmake/dmap)
include(CMakePackageConfigHelpers)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/dmapConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES cmake/dmapConfig.cmake cmake/FindNIFTI.cmake ${PROJECT_BINARY_DIR}/dmapConfigVersion.cmake
  DESTINATION lib/cmake/dmap)
configure_file(cmake/dmap.pc.in ${PROJECT_BINARY_DIR}/dmap.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/dmap.pc DESTINATION lib/pkgconfig)

if(DMAP_FUZZ)
  add_subdirectory(fuzz)
endif()

if(DMAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
