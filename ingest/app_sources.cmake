list(APPEND AOSAT_INGEST_APP_SOURCES
  src/time_correlation.cpp
)
