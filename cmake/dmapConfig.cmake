# find_package(dmap): dmap::core (distance maps: analytic, mesh, mask), dmap::vdbio
# (VDB/NanoVDB/EXR/mesh/mask files, scenes) and dmap::render (the ray marcher), with
# the Debian packages they need found the way dmap's own build finds them.
include(CMakeFindDependencyMacro)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_LIST_DIR})
find_dependency(TBB CONFIG)
find_dependency(Imath CONFIG)
find_dependency(OpenEXR 3 CONFIG)
if(NOT TARGET OpenVDB::openvdb)
  find_path(DMAP_OPENVDB_MODULE_DIR FindOpenVDB.cmake
    PATH_SUFFIXES lib/${CMAKE_LIBRARY_ARCHITECTURE}/cmake/OpenVDB lib/cmake/OpenVDB lib64/cmake/OpenVDB share/OpenVDB/cmake)
  list(APPEND CMAKE_MODULE_PATH ${DMAP_OPENVDB_MODULE_DIR})
  find_dependency(OpenVDB)
endif()
find_dependency(nlohmann_json 3)
find_dependency(PNG)
find_dependency(OpenMesh)
find_dependency(ZLIB)
find_dependency(NIFTI)
find_dependency(PkgConfig)
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
pkg_check_modules(BLOSC REQUIRED IMPORTED_TARGET blosc)
include(${CMAKE_CURRENT_LIST_DIR}/dmapTargets.cmake)
