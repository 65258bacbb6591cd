# DDS benchmarks (owner: dds): run by bench/run_dds_bench.sh, never by CTest.
add_executable(aosat-dds-bench dds_bench.cpp)
target_link_libraries(aosat-dds-bench PRIVATE aosat_dds)
