# Tests of the emulator's application part (instruments, packets, pass scheduler) and the
# end-to-end round trip through the ingest chain.
aosat_add_test(pass_round_trip_test SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/pass_round_trip_test.cpp
               LIBS aosat_emulator aosat_ingest)
aosat_add_test(pass_emulator_test SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/pass_emulator_test.cpp
               LIBS aosat_emulator)
aosat_add_test(packet_encoder_test SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/packet_encoder_test.cpp
               LIBS aosat_emulator)
target_include_directories(packet_encoder_test PRIVATE ${PROJECT_SOURCE_DIR}/emulator/src)
aosat_add_test(instruments_test SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/instruments_test.cpp
               LIBS aosat_emulator)
target_include_directories(instruments_test PRIVATE ${PROJECT_SOURCE_DIR}/emulator/src)
