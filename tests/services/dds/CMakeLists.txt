# Tests of the DDS layer, the daemons and the multi-process runs (owner: dds).
aosat_add_test(dds_entity_test SOURCES dds_entity_test.cpp LIBS aosat_dds)
aosat_add_test(dds_qos_config_test SOURCES dds_qos_config_test.cpp LIBS aosat_dds)
aosat_add_test(dds_durability_test SOURCES dds_durability_test.cpp LIBS aosat_dds)
aosat_add_test(dds_security_test SOURCES dds_security_test.cpp LIBS aosat_dds)
add_dependencies(dds_security_test aosat-dds-probe)
aosat_add_test(dds_telemetry_bridge_test SOURCES dds_telemetry_bridge_test.cpp LIBS aosat_dds_telemetry aosat_emulator)
# The station front end of the multi-process tests (a helper program, not a test).
add_executable(dds_test_station dds_test_station.cpp)
target_link_libraries(dds_test_station PRIVATE aosat_emulator nlohmann_json::nlohmann_json)
aosat_add_test(dds_pipeline_test SOURCES dds_pipeline_test.cpp
               LIBS aosat_dds_telemetry aosat_products nlohmann_json::nlohmann_json hdf5::hdf5)
add_dependencies(dds_pipeline_test dds_test_station aosat-ingestd aosat-archiverd)
if(TARGET aosat)
  # The comparison with `aosat ingest` of the raw archive (one archive path).
  target_compile_definitions(dds_pipeline_test PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
  add_dependencies(dds_pipeline_test aosat)
  if(TARGET aosat-reconstructd)
    add_dependencies(dds_pipeline_test aosat-reconstructd)
  endif()
endif()
# aosat-checkd beside the archiver: its final anomalies, and what archiverd stores of them, equal
# `aosat check` of the archived product.
if(TARGET aosat-checkd AND TARGET aosat)
  aosat_add_test(checkd_pipeline_test SOURCES checkd_pipeline_test.cpp
                 LIBS aosat_dds_anomaly aosat_products nlohmann_json::nlohmann_json)
  add_dependencies(checkd_pipeline_test aosat aosat-ingestd aosat-archiverd aosat-checkd)
endif()
# aosat-twind's queue across a SIGKILL mid-replay (a small region: seconds of replay; skipped
# under the sanitizers, AOSAT_UNDER_SANITIZER).
if(TARGET aosat-twind AND TARGET aosat)
  aosat_add_test(twind_queue_test SOURCES twind_queue_test.cpp LIBS aosat_dds aosat_products)
  add_dependencies(twind_queue_test aosat aosat-twind)
endif()
# Two network namespaces joined by a veth pair; skipped (77) where namespaces cannot be made.
add_test(NAME dds_netns_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/dds_netns_test.sh ${PROJECT_BINARY_DIR}
                 ${PROJECT_SOURCE_DIR})
set_tests_properties(dds_netns_test PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
# SIGKILL of ingestd, archiverd and checkd mid-pass, each restarted: the product equals
# `aosat ingest` of the raw archive, checkd's final anomalies equal `aosat check`.
if(TARGET aosat-checkd AND TARGET aosat)
  aosat_add_test(daemon_sigkill_test SOURCES daemon_sigkill_test.cpp
                 LIBS aosat_dds_anomaly aosat_products nlohmann_json::nlohmann_json)
  add_dependencies(daemon_sigkill_test aosat dds_test_station aosat-ingestd aosat-archiverd
                   aosat-checkd)
endif()
# Two passes on the archiver's domain at once: the first archived whole, the second refused, logged.
if(TARGET aosat)
  aosat_add_test(archiverd_two_passes_test SOURCES archiverd_two_passes_test.cpp LIBS aosat_dds aosat_products)
  add_dependencies(archiverd_two_passes_test aosat aosat-ingestd aosat-archiverd)
endif()
# ingestd's automatic pass ids: a killed pass resumed under its id, an ended one followed by a new.
if(TARGET aosat)
  aosat_add_test(ingestd_auto_pass_id_test SOURCES ingestd_auto_pass_id_test.cpp LIBS aosat_dds)
  add_dependencies(ingestd_auto_pass_id_test aosat aosat-ingestd)
endif()
