# Application layer of the receive chain (see ingest/README.md).
list(APPEND AOSAT_INGEST_APP_SOURCES
  src/telemetry_dictionary.cpp
  src/telemetry_decoder.cpp
  src/image_assembler.cpp
  src/duplicate_filter.cpp
  src/time_correlation.cpp
  src/receiver.cpp
)
