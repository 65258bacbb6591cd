# Link-layer decode throughput (bench/run_decode_bench.sh); never a CTest test. It reaches the
# private RS stage header to time the stage alone as well as the whole chain.
if(TARGET aosat_ingest AND TARGET aosat_emulator)
  add_executable(decode_throughput decode_throughput.cpp)
  target_link_libraries(decode_throughput PRIVATE aosat_ingest aosat_emulator fec::fec)
  target_include_directories(decode_throughput PRIVATE "${PROJECT_SOURCE_DIR}/ingest/src")
endif()
