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

# The man page, generated from the program's own --help (Debian's help2man), so it
# cannot drift; and the bash completion (tests/check_cli_docs.py checks both).
find_program(DMAP_HELP2MAN help2man)
if(DMAP_HELP2MAN AND NOT DMAP_SANITIZE) # (a sanitized program would need its options at build time)
  add_custom_command(OUTPUT ${PROJECT_BINARY_DIR}/man/dmap.1
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/man
    COMMAND bash ${PROJECT_SOURCE_DIR}/cmake/dmap_man.sh $<TARGET_FILE:dmap> ${PROJECT_BINARY_DIR}/man/dmap.1
    DEPENDS dmap ${PROJECT_SOURCE_DIR}/cmake/dmap_man.sh VERBATIM)
  add_custom_target(dmap_man ALL DEPENDS ${PROJECT_BINARY_DIR}/man/dmap.1)
  install(FILES ${PROJECT_BINARY_DIR}/man/dmap.1 DESTINATION share/man/man1)
endif()
install(FILES dmap-completion.bash DESTINATION share/bash-completion/completions RENAME dmap)
