# aosat_playback: a stored pass product republished on DDS (`aosat replay`, docs/dds.md
# "Playback"); products (PassReader, the stored reconstruct / twin / check results) in, the
# telemetry topics and the later stages' topics out. Not the DEM twin replay (services/replay).
add_library(aosat_playback src/pass_playback.cpp src/stored_results.cpp)
target_include_directories(aosat_playback PUBLIC include)
target_link_libraries(aosat_playback PUBLIC aosat_dds_telemetry aosat_products
                      PRIVATE aosat_dds_reconstruct aosat_dds_anomaly)
