# aosat-checkd: a thin main over aosat_checkd (DDS telemetry -> checks/ -> Anomaly topic).
add_library(aosat_checkd check_daemon.cpp)
target_include_directories(aosat_checkd PUBLIC .)
target_link_libraries(aosat_checkd PUBLIC aosat_dds_telemetry aosat_dds_anomaly aosat_checks
                      aosat_products)
add_executable(aosat-checkd main.cpp)
target_link_libraries(aosat-checkd PRIVATE aosat_checkd)
target_compile_definitions(aosat_checkd PRIVATE AOSAT_VERSION="${PROJECT_VERSION}")
