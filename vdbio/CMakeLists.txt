# dmap::vdbio: every file format (grids, scenes, meshes, masks, images) and the
# scene-object builder that reads them. Every .cpp in this folder belongs to it.
file(GLOB DMAP_VDBIO_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(dmap_vdbio STATIC ${DMAP_VDBIO_SOURCES})
add_library(dmap::vdbio ALIAS dmap_vdbio)
target_link_libraries(dmap_vdbio PUBLIC dmap_core nlohmann_json::nlohmann_json)
# Format libraries (one line each, so parallel work does not collide):
target_link_libraries(dmap_vdbio PRIVATE OpenEXR::OpenEXR PNG::PNG)
# ZIP chunks of EXR files, written through OpenEXRCore (exr_io.cpp; libdeflate-dev).
# (OpenVDB's FindOpenEXR module, first on the module path, has no OpenEXRCore target.)
find_library(DMAP_DEFLATE deflate REQUIRED)
find_library(DMAP_OPENEXR_CORE OpenEXRCore-3_1 REQUIRED)
target_link_libraries(dmap_vdbio PRIVATE ${DMAP_DEFLATE} ${DMAP_OPENEXR_CORE})
target_link_libraries(dmap_vdbio PRIVATE OpenMeshCore)
# NIfTI-1 masks (Debian's libnifti2-dev; its CMake config references a missing
# /usr/lib/libznz.so.3.0.0 on Debian 12, so the libraries are found directly).
find_library(DMAP_NIFTIIO niftiio REQUIRED)
find_library(DMAP_ZNZ znz REQUIRED)
target_include_directories(dmap_vdbio PRIVATE /usr/include/nifti)
target_link_libraries(dmap_vdbio PRIVATE ${DMAP_NIFTIIO} ${DMAP_ZNZ} ZLIB::ZLIB)
# Blosc chunks of .vdb files, decoded by the direct reader (vdb_direct.cpp; libblosc-dev).
find_library(DMAP_BLOSC blosc REQUIRED)
target_link_libraries(dmap_vdbio PRIVATE ${DMAP_BLOSC})
# Not vdb_direct.cpp and exr_io.cpp: GCC 12 warns "Missing counts for called
# function" there (a function with a target attribute, an inlined NanoVDB
# helper), a warning no option turns off; their time is page faults, LZ4 and
# libdeflate anyway.
dmap_pgo(dmap_vdbio ${CMAKE_CURRENT_SOURCE_DIR}/nvdb_file.cpp)
