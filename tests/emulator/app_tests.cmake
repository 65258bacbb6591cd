# Tests of the emulator's application part (instruments, packets, pass scheduler) and the
# end-to-end round trip through the ingest chain.
aosat_add_test(pass_round_trip_test SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/pass_round_trip_test.cpp
               LIBS aosat_emulator aosat_ingest)
