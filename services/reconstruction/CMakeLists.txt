# The reconstruction of a pass (spin smoother, tracks, bed profiles, experiment science) as one
# library call, shared by `aosat reconstruct` and aosat-reconstructd. DDS-free: it takes plain
# ingest types and hands its tables to products/.
if(NOT TARGET aosat_reconstruct)
  return()
endif()
add_library(aosat_pass_reconstruction src/pass_reconstruction.cpp src/live_reconstruction.cpp)
target_include_directories(aosat_pass_reconstruction PUBLIC include PRIVATE src)
target_link_libraries(aosat_pass_reconstruction PUBLIC aosat_products aosat_geometry
                      PRIVATE aosat_reconstruct)
