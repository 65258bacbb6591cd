# Tests of the DDS layer, the daemons and the multi-process runs (owner: dds).
aosat_add_test(dds_entity_test SOURCES dds_entity_test.cpp LIBS aosat_dds)
aosat_add_test(dds_qos_config_test SOURCES dds_qos_config_test.cpp LIBS aosat_dds)
aosat_add_test(dds_durability_test SOURCES dds_durability_test.cpp LIBS aosat_dds)
aosat_add_test(dds_security_test SOURCES dds_security_test.cpp LIBS aosat_dds)
add_dependencies(dds_security_test aosat-dds-probe)
aosat_add_test(dds_telemetry_bridge_test SOURCES dds_telemetry_bridge_test.cpp LIBS aosat_dds_telemetry aosat_emulator)
