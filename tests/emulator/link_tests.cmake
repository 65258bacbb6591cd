# Link-side emulator tests: encoder (against the ICD and libfec) and fault injector.
foreach(unit link_encoder fault_injection)
  aosat_add_test(emulator_${unit}_test SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/${unit}_test.cpp
                 LIBS aosat_emulator fec::fec)
endforeach()
