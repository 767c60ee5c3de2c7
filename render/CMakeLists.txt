# render/: camera, ray marcher with empty-space leaping, shading, compositing,
# AOVs. NanoVDB grids only: it does not link libopenvdb and includes nothing from
# vdbio/ (finished bands of the image leave through RenderSettings::halfBands).
dmap_component(dmap_render render DEPENDS dmap_scene dmap_grid dmap_analytic dmap_base)
# A measuring build only (tests/bench/bench_unused_paths.sh): the renderer without
# the code for AOVs, binary/Gaussian normals and the compositing loop, to show that
# a scene using none of them pays nothing for it.
option(DMAP_RENDER_PLAIN_ONLY "Renderer without AOV, normal-field and compositing code (benchmark builds)" OFF)
if(DMAP_RENDER_PLAIN_ONLY)
  target_compile_definitions(dmap_render PRIVATE DMAP_RENDER_PLAIN_ONLY)
endif()

# Every object of the OpenVDB-free libraries linked into a program without
# libopenvdb: one of them that uses libopenvdb fails this link.
add_executable(dmap_openvdb_free ${PROJECT_SOURCE_DIR}/cmake/openvdb_free_main.cpp
  $<TARGET_OBJECTS:dmap_render> $<TARGET_OBJECTS:dmap_scene> $<TARGET_OBJECTS:dmap_grid>
  $<TARGET_OBJECTS:dmap_analytic> $<TARGET_OBJECTS:dmap_base>)
target_link_libraries(dmap_openvdb_free PRIVATE dmap_options TBB::tbb Imath::Imath)
target_link_options(dmap_openvdb_free PRIVATE -Wl,--no-undefined)
