# dmap::render: camera, ray marcher with empty-space leaping, shading, compositing,
# AOVs (issue 3). Every .cpp in this folder belongs to it.
file(GLOB DMAP_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(dmap_render STATIC ${DMAP_RENDER_SOURCES})
add_library(dmap::render ALIAS dmap_render)
target_link_libraries(dmap_render PUBLIC dmap_vdbio dmap_core TBB::tbb)
dmap_pgo(dmap_render ${DMAP_RENDER_SOURCES})
