# Twin I/O tests: one binary per unit under test.
aosat_add_test(twin_grain_sample_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/grain_sample_test.cpp LIBS aosat_twin)
aosat_add_test(twin_lammps_data_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/lammps_data_test.cpp LIBS aosat_twin)
aosat_add_test(twin_grain_generator_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/grain_generator_test.cpp LIBS aosat_twin)
aosat_add_test(twin_h5md_writer_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/h5md_writer_test.cpp LIBS aosat_twin hdf5::hdf5)
aosat_add_test(twin_scene_config_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/scene_config_test.cpp LIBS aosat_twin)
aosat_add_test(twin_scene_devices_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/scene_devices_test.cpp LIBS aosat_twin)
aosat_add_test(twin_checkpoint_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/checkpoint_test.cpp LIBS aosat_twin)
aosat_add_test(twin_settled_bed_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/settled_bed_test.cpp LIBS aosat_twin)
# Three heaps of 400 grains, ~10 s optimised: too slow under ASan, so labelled no_sanitizer
# (aosat_add_test has no label argument; same steps, plus LABELS).
add_executable(twin_angle_of_repose_test ${CMAKE_CURRENT_LIST_DIR}/angle_of_repose_test.cpp)
target_link_libraries(twin_angle_of_repose_test PRIVATE Catch2::Catch2WithMain aosat_twin)
catch_discover_tests(twin_angle_of_repose_test TEST_PREFIX "twin_angle_of_repose_test:"
                     PROPERTIES TIMEOUT 600 LABELS no_sanitizer)
# The scene format against the benchmark driver's own uniform-field case: runs bench/twin's
# twin_bench (a second or so), so only where the benchmarks are built.
if(AOSAT_BUILD_BENCH)
  aosat_add_test(twin_scene_bench_peer_test
                 SOURCES ${CMAKE_CURRENT_LIST_DIR}/scene_bench_peer_test.cpp LIBS aosat_twin)
  target_include_directories(twin_scene_bench_peer_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/services)
  target_compile_definitions(twin_scene_bench_peer_test PRIVATE
                             AOSAT_TWIN_BENCH_EXE="$<TARGET_FILE:twin_bench>")
  add_dependencies(twin_scene_bench_peer_test twin_bench)
endif()
