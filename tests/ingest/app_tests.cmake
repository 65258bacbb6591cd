# Tests of ingest's application layer: dictionary, packet decoding, images, time, duplicates.
foreach(t telemetry_dictionary_test telemetry_decoder_test image_assembler_test
          time_correlation_test duplicate_filter_test receiver_test)
  aosat_add_test(${t} SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/${t}.cpp
                 ${CMAKE_CURRENT_SOURCE_DIR}/app_fixtures.hpp LIBS aosat_ingest)
endforeach()
