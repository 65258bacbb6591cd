# aosat-reconstructd: a thin main over aosat_reconstructd (DDS telemetry -> live spin state and
# bed profiles; at pass end the pass's reconstruction -> DDS, for the archiver to write).
if(NOT TARGET aosat_pass_reconstruction)
  return()
endif()
add_library(aosat_reconstructd reconstruct_daemon.cpp)
target_include_directories(aosat_reconstructd PUBLIC .)
target_link_libraries(aosat_reconstructd PUBLIC aosat_dds_telemetry aosat_dds_reconstruct
                      aosat_pass_reconstruction aosat_geometry)
add_executable(aosat-reconstructd main.cpp)
target_link_libraries(aosat-reconstructd PRIVATE aosat_reconstructd)
