# dmap::render: camera, ray marcher, shading (issue 3). Empty until the renderer lands.
add_library(dmap_render INTERFACE)
add_library(dmap::render ALIAS dmap_render)
target_link_libraries(dmap_render INTERFACE dmap_vdbio)
