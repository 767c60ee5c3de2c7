# fuzz/: one libFuzzer target per reader (-DDMAP_FUZZ=ON with clang++), built
# under AddressSanitizer and UndefinedBehaviorSanitizer. The targets link only the
# readers' sources (core/base, grid, analytic, scene and the readers of vdbio),
# not the renderer or the algorithms, so the clang build stays small.
# .ci/fuzz builds them, replays fuzz/regressions/ and runs each for a bounded time.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "dmap: DMAP_FUZZ needs clang++ (-DCMAKE_CXX_COMPILER=clang++; Debian: clang, libfuzzer-14-dev)")
endif()

set(DMAP_FUZZ_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
file(GLOB DMAP_FUZZ_CORE CONFIGURE_DEPENDS
  ${PROJECT_SOURCE_DIR}/core/base/*.cpp ${PROJECT_SOURCE_DIR}/core/grid/*.cpp
  ${PROJECT_SOURCE_DIR}/core/analytic/*.cpp ${PROJECT_SOURCE_DIR}/core/scene/*.cpp)
set(DMAP_FUZZ_READERS atomic_file exr_io mask_io mesh_check mesh_io nvdb_file scene_file vdb_direct vdb_file)
list(TRANSFORM DMAP_FUZZ_READERS PREPEND ${PROJECT_SOURCE_DIR}/vdbio/)
list(TRANSFORM DMAP_FUZZ_READERS APPEND .cpp)
add_library(dmap_fuzz_readers STATIC EXCLUDE_FROM_ALL ${DMAP_FUZZ_CORE} ${DMAP_FUZZ_READERS})
target_include_directories(dmap_fuzz_readers PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(dmap_fuzz_readers PUBLIC NANOVDB_USE_ZIP NANOVDB_USE_BLOSC) # as dmap_vdbio
target_compile_options(dmap_fuzz_readers PUBLIC ${DMAP_FUZZ_FLAGS} PRIVATE -fsanitize=fuzzer-no-link)
target_link_options(dmap_fuzz_readers PUBLIC -fsanitize=address,undefined)
target_link_libraries(dmap_fuzz_readers PUBLIC dmap_options OpenVDB::openvdb TBB::tbb nlohmann_json::nlohmann_json
  OpenEXR::OpenEXR OpenEXR::OpenEXRCore PkgConfig::DEFLATE PkgConfig::BLOSC OpenMeshCore NIFTI::niftiio ZLIB::ZLIB
  Imath::Imath)

add_custom_target(dmap_fuzzers)
# dmap_fuzz_target(NAME SOURCE [DEFINITIONS...])
function(dmap_fuzz_target name source)
  add_executable(${name} EXCLUDE_FROM_ALL ${source})
  target_compile_definitions(${name} PRIVATE ${ARGN})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE dmap_fuzz_readers)
  add_dependencies(dmap_fuzzers ${name})
endfunction()

dmap_fuzz_target(fuzz_scene fuzz_scene.cpp)
dmap_fuzz_target(fuzz_vdb fuzz_vdb.cpp)
dmap_fuzz_target(fuzz_nvdb fuzz_nvdb.cpp)
dmap_fuzz_target(fuzz_exr fuzz_exr.cpp)
foreach(ext ply obj stl off om)
  dmap_fuzz_target(fuzz_${ext} fuzz_mesh.cpp DMAP_FUZZ_MESH_EXT="${ext}")
endforeach()
foreach(ext nii nii.gz nrrd nhdr raw)
  string(REPLACE "." "_" id ${ext})
  dmap_fuzz_target(fuzz_${id} fuzz_mask.cpp DMAP_FUZZ_MASK_EXT="${ext}")
endforeach()

# Seeds that need dmap's writers (OM, binary PLY/STL, EXR, empty NanoVDB grids).
add_executable(dmap_fuzz_seeds EXCLUDE_FROM_ALL make_seeds.cpp)
target_link_libraries(dmap_fuzz_seeds PRIVATE dmap_fuzz_readers)
target_compile_options(dmap_fuzz_seeds PRIVATE -fsanitize=fuzzer-no-link)
add_dependencies(dmap_fuzzers dmap_fuzz_seeds)
