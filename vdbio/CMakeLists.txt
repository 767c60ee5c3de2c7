# vdbio/: every file format in and out (.vdb, .nvdb, EXR, PNG, meshes, masks) and
# the scene file.
dmap_component(dmap_vdbio vdbio DEPENDS dmap_scene dmap_levelset dmap_mesh
  LINKS nlohmann_json::nlohmann_json
  PRIVATE_LINKS OpenEXR::OpenEXR OpenEXR::OpenEXRCore PkgConfig::DEFLATE PkgConfig::BLOSC PNG::PNG
                OpenMeshCore NIFTI::niftiio ZLIB::ZLIB)
# NanoVDB's ZIP and BLOSC file codecs in nanovdb/util/IO.h, the same in every
# translation unit that includes it (its templates must not differ between them).
target_compile_definitions(dmap_vdbio PUBLIC NANOVDB_USE_ZIP NANOVDB_USE_BLOSC)
