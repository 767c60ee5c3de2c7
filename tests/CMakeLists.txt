# doctest suites: every tests/test_*.cpp joins one executable; ctest runs each
# file as its own test, labelled
#   unit: in-process tests of the libraries (ctest -L unit: seconds),
#   cli:  tests that run the dmap program (process, files, exit statuses).
# Tests find the dmap program and data through these definitions.
file(GLOB DMAP_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(dmap_tests ${DMAP_TEST_SOURCES})
target_include_directories(dmap_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dmap_tests PRIVATE dmap_cli)
target_compile_definitions(dmap_tests PRIVATE
  DMAP_EXE="$<TARGET_FILE:dmap>" DMAP_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  DMAP_SCENES_DIR="${PROJECT_SOURCE_DIR}/scenes")
add_dependencies(dmap_tests dmap)

set(DMAP_CLI_TEST_FILES test_bad_inputs_cli test_batch_cli test_cli_convert test_faults_cli test_mesh_cli test_nvdb_damage test_outputs_cli test_program test_reader_damage test_render_cli test_stability_cli test_sweep_cli)
foreach(src ${DMAP_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  if(name STREQUAL "test_main")
    continue()
  endif()
  string(REPLACE "test_" "" short ${name})
  set(label unit)
  if(name IN_LIST DMAP_CLI_TEST_FILES)
    set(label cli)
  endif()
  add_test(NAME ${label}.${short} COMMAND dmap_tests --source-file=*/${name}.cpp
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(${label}.${short} PROPERTIES LABELS ${label})
endforeach()

# Python checks with Debian's independent readers.
file(GLOB DMAP_PY_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/check_*.py)
foreach(py ${DMAP_PY_TESTS})
  get_filename_component(name ${py} NAME_WE)
  add_test(NAME cli.${name} COMMAND /usr/bin/python3 ${py} $<TARGET_FILE:dmap> ${CMAKE_CURRENT_BINARY_DIR}/${name})
  set_tests_properties(cli.${name} PROPERTIES LABELS cli)
endforeach()

# A real single-node Slurm runs a job array of dmap renders (skipped, exit 77,
# without Slurm's packages or root).
add_test(NAME cli.slurm_array COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm_array_test.sh $<TARGET_FILE:dmap>)
set_tests_properties(cli.slurm_array PROPERTIES LABELS cli SKIP_RETURN_CODE 77 TIMEOUT 300)

# Blender reads a .vdb (Volume, Volume to Mesh, Cycles) and an EXR (compositor); its
# vertices and pixels are measured against dmap's (docs/blender.md). Skipped, exit 77,
# without Debian's blender.
add_test(NAME cli.blender COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/blender_test.sh $<TARGET_FILE:dmap>)
set_tests_properties(cli.blender PROPERTIES LABELS cli SKIP_RETURN_CODE 77 TIMEOUT 120)

# The installed library: a find_package(dmap) project converts and renders a sphere.
if(NOT DMAP_SANITIZE)
  add_test(NAME cli.consumer COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/consumer_test.sh ${PROJECT_BINARY_DIR})
  set_tests_properties(cli.consumer PROPERTIES LABELS cli TIMEOUT 600)
endif()
