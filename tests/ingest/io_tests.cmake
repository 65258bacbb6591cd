# Tests of ingest's I/O layer (byte sources). Guarded: tests/ingest/CMakeLists.txt may include
# this file more than once.
if(NOT TARGET ingest_byte_source_tests)
  aosat_add_test(ingest_byte_source_tests SOURCES byte_source_test.cpp LIBS aosat_ingest Threads::Threads)
endif()
