# aosat-archiverd: a thin main over aosat_archiverd (DDS -> HDF5 product + SQLite catalogue).
add_library(aosat_archiverd archive_daemon.cpp anomaly_store.cpp)
target_include_directories(aosat_archiverd PUBLIC .)
target_link_libraries(aosat_archiverd PUBLIC aosat_dds_telemetry aosat_dds_anomaly aosat_products
                      PRIVATE nlohmann_json::nlohmann_json)
add_executable(aosat-archiverd main.cpp)
target_link_libraries(aosat-archiverd PRIVATE aosat_archiverd)
