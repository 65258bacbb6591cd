list(APPEND AOSAT_EMULATOR_LINK_SOURCES
  src/link_encoder.cpp
  src/fault_injection.cpp
)
