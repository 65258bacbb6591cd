# Tests of ingest, split by part like ingest/ itself (each file registers its own test binaries).
include(${CMAKE_CURRENT_SOURCE_DIR}/link_tests.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/app_tests.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/io_tests.cmake OPTIONAL)
