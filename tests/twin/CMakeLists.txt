include(${CMAKE_CURRENT_SOURCE_DIR}/core_tests.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/io_tests.cmake OPTIONAL)
