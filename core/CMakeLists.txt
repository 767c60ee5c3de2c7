# dmap::core: analytic SDFs, narrow-band sampling, encodings, error metrics.
add_library(dmap_core
  errors.cpp shapes.cpp narrowband.cpp encoding.cpp nano.cpp error_metrics.cpp)
add_library(dmap::core ALIAS dmap_core)
target_include_directories(dmap_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dmap_core PUBLIC OpenVDB::openvdb TBB::tbb dmap_options ZLIB::ZLIB)
