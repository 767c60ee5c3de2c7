# cli/: the dmap program: its commands and the build pipelines that join the
# readers (vdbio) to the algorithms (core) and the renderer.
file(GLOB DMAP_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM DMAP_CLI_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/main.cpp)
dmap_component(dmap_cli cli SOURCES ${DMAP_CLI_SOURCES}
  DEPENDS dmap_render dmap_vdbio dmap_mask dmap_mesh dmap_levelset LINKS CLI11::CLI11)

add_executable(dmap main.cpp)
target_link_libraries(dmap PRIVATE dmap_cli)
set_target_properties(dmap PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
install(TARGETS dmap RUNTIME DESTINATION bin)
target_compile_definitions(dmap_cli PRIVATE DMAP_SWEEP_PLOT="${CMAKE_CURRENT_SOURCE_DIR}/sweep_plot.py")
install(FILES sweep_plot.py DESTINATION share/dmap)
