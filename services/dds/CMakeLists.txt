# aosat_dds: RAII C++ layer over the Cyclone DDS C API, typed by the idlc-generated topic types,
# with QoS classes from configs/qos.toml (embedded) and DDS Security from a daemon's [dds] table.
add_library(aosat_dds
  src/entity.cpp
  src/qos_config.cpp
  src/health.cpp
)
target_include_directories(aosat_dds PUBLIC include)
target_link_libraries(aosat_dds PUBLIC aosat_dds_types aosat_common CycloneDDS::ddsc)
aosat_embed_text(aosat_dds qos_toml "${PROJECT_SOURCE_DIR}/configs/qos.toml")

# Decoded telemetry (ingest types) <-> topics: used by the daemons and the checking subscribers.
add_library(aosat_dds_telemetry src/telemetry_bridge.cpp)
target_include_directories(aosat_dds_telemetry PUBLIC include)
target_link_libraries(aosat_dds_telemetry PUBLIC aosat_dds aosat_ingest)

# The reconstruction of a pass (products' plain tables) <-> the PassReconstruction topic.
add_library(aosat_dds_reconstruct src/reconstruct_bridge.cpp)
target_include_directories(aosat_dds_reconstruct PUBLIC include)
target_link_libraries(aosat_dds_reconstruct PUBLIC aosat_dds aosat_products)

add_executable(aosat-dds-probe tools/dds_probe.cpp)
target_link_libraries(aosat-dds-probe PRIVATE aosat_dds)

# Anomalies (products::Anomaly) <-> the Anomaly topic: aosat-checkd and aosat-archiverd.
add_library(aosat_dds_anomaly src/anomaly_bridge.cpp)
target_include_directories(aosat_dds_anomaly PUBLIC include)
target_link_libraries(aosat_dds_anomaly PUBLIC aosat_dds aosat_products)
