# aosat-ingestd: a thin main over aosat_ingestd (station -> raw archive -> receive chain -> DDS).
add_library(aosat_ingestd ingest_daemon.cpp)
target_include_directories(aosat_ingestd PUBLIC .)
target_link_libraries(aosat_ingestd PUBLIC aosat_dds_telemetry aosat_products aosat_ingest
                      Threads::Threads)
add_executable(aosat-ingestd main.cpp)
target_link_libraries(aosat-ingestd PRIVATE aosat_ingestd)
