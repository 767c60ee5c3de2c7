# dmap::vdbio: every file format (grids, scenes, meshes, masks, images) and the
# scene-object builder that reads them.
add_library(dmap_vdbio atomic_file.cpp vdb_file.cpp scene.cpp build.cpp build_mesh.cpp build_mask.cpp)
add_library(dmap::vdbio ALIAS dmap_vdbio)
target_link_libraries(dmap_vdbio PUBLIC dmap_core nlohmann_json::nlohmann_json)
