# The two programs (cli/commands.h). dmap-openvdb: the complete program. dmap: the
# front end users run; it does not link libopenvdb (-Wl,--as-needed drops it, as
# no code it links refers to it) and hands what needs OpenVDB to dmap-openvdb
# through handover.cpp, which stands in for cmd_convert, cmd_info and
# render_openvdb there.
add_library(dmap_cli OBJECT main.cpp input.cpp cmd_render.cpp)
target_link_libraries(dmap_cli PUBLIC dmap_render dmap_vdbio dmap_core CLI11::CLI11)

add_executable(dmap-openvdb cmd_convert.cpp cmd_info.cpp render_openvdb.cpp)
target_link_libraries(dmap-openvdb PRIVATE dmap_cli)

add_executable(dmap handover.cpp)
target_link_libraries(dmap PRIVATE dmap_cli)
# The front end execs dmap-openvdb from its own folder: build both, always.
add_dependencies(dmap dmap-openvdb)

set_target_properties(dmap dmap-openvdb PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
