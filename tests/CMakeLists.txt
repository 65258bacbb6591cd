# One folder of Catch2 tests per library or service; one file per unit under test.
# aosat_add_test(NAME SOURCES... LIBS ...) builds one test binary and registers its cases with CTest.
function(aosat_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE Catch2::Catch2WithMain ${T_LIBS})
  # tests/support: helpers shared by the whole suite (temp_dir.hpp: the one temporary-path helper)
  target_include_directories(${name} PRIVATE "${CMAKE_CURRENT_FUNCTION_LIST_DIR}/support")
  target_compile_definitions(${name} PRIVATE
    AOSAT_CONFIG_DIR="${AOSAT_CONFIG_DIR}"
    AOSAT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    AOSAT_BINARY_DIR="${PROJECT_BINARY_DIR}")
  catch_discover_tests(${name} TEST_PREFIX "${name}:" PROPERTIES TIMEOUT 600)
endfunction()

foreach(module geometry ingest emulator reconstruct twin products fit checks plots report services deploy)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt")
    add_subdirectory(${module})
  endif()
endforeach()
