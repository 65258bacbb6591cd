# Application part of the spacecraft emulator (see emulator/README.md).
list(APPEND AOSAT_EMULATOR_APP_SOURCES
  src/truth.cpp
  src/packet_encoder.cpp
  src/instruments.cpp
  src/image_renderer.cpp
  src/pass_emulator.cpp
  src/anomaly_injection.cpp
  src/experiment_physics.cpp
)
