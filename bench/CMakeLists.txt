# Benchmarks: run on demand (bench/run_*.sh), never as timed tests. Each prints a table and
# writes it under bench/results/.
foreach(module ingest reconstruct twin services)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt")
    add_subdirectory(${module})
  endif()
endforeach()
