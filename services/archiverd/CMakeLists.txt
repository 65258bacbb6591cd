# aosat-archiverd: a thin main over aosat_archiverd (DDS -> products::PassArchiver: HDF5 product +
# SQLite catalogue + missing report; /reconstruct and /anomalies of the later stages).
add_library(aosat_archiverd archive_daemon.cpp reconstruct_results.cpp anomaly_store.cpp)
target_include_directories(aosat_archiverd PUBLIC .)
target_link_libraries(aosat_archiverd PUBLIC aosat_dds_telemetry aosat_dds_reconstruct aosat_dds_anomaly
                      aosat_products PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(aosat_archiverd PRIVATE AOSAT_VERSION="${PROJECT_VERSION}")
add_executable(aosat-archiverd main.cpp)
target_link_libraries(aosat-archiverd PRIVATE aosat_archiverd)
