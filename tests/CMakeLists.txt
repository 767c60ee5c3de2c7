# doctest suite: every tests/test_*.cpp joins one executable, run through ctest.
# Tests find the dmap program and data through these definitions.
file(GLOB DMAP_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(dmap_tests ${DMAP_TEST_SOURCES})
target_link_libraries(dmap_tests PRIVATE dmap_render dmap_vdbio dmap_core)
target_compile_definitions(dmap_tests PRIVATE
  DMAP_EXE="$<TARGET_FILE:dmap>" DMAP_FULL_EXE="$<TARGET_FILE:dmap-openvdb>" DMAP_TESTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  DMAP_SCENES_DIR="${PROJECT_SOURCE_DIR}/scenes")
# DMAP_EXE is the front end, which hands convert, info and scene renders to
# dmap-openvdb: the CLI tests exercise both programs.
add_dependencies(dmap_tests dmap dmap-openvdb)
add_test(NAME unit COMMAND dmap_tests WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
# Python checks with Debian's independent readers live beside the unit tests.
file(GLOB DMAP_PY_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/check_*.py)
foreach(py ${DMAP_PY_TESTS})
  get_filename_component(name ${py} NAME_WE)
  add_test(NAME ${name} COMMAND /usr/bin/python3 ${py} $<TARGET_FILE:dmap> ${CMAKE_CURRENT_BINARY_DIR}/${name})
endforeach()
