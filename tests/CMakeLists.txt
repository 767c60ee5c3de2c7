# doctest suite, one executable, run through ctest.
add_executable(dmap_tests test_main.cpp)
target_link_libraries(dmap_tests PRIVATE dmap_render dmap_vdbio dmap_core)
add_test(NAME unit COMMAND dmap_tests)
