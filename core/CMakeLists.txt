# dmap::core: analytic SDFs, narrow-band sampling, mesh distances, surface nets,
# encodings, error metrics. Every .cpp in this folder belongs to it.
file(GLOB DMAP_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(dmap_core STATIC ${DMAP_CORE_SOURCES})
add_library(dmap::core ALIAS dmap_core)
target_include_directories(dmap_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dmap_core PUBLIC OpenVDB::openvdb TBB::tbb dmap_options ZLIB::ZLIB)
