# The dmap program.
add_executable(dmap main.cpp input.cpp cmd_convert.cpp cmd_info.cpp cmd_render.cpp)
target_link_libraries(dmap PRIVATE dmap_render dmap_vdbio dmap_core CLI11::CLI11)
set_target_properties(dmap PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
