# Tests of services/playback (`aosat replay`): in-process playbacks on a private DDS domain (the
# stored telemetry and the stored reconstruct, twin and check results, the range command), and
# the CLI feeding aosat-archiverd as separate processes.
aosat_add_test(playback_tests SOURCES playback_test.cpp
               LIBS aosat_playback aosat_dds_telemetry aosat_dds_reconstruct aosat_products)
add_dependencies(playback_tests aosat aosat-archiverd)
