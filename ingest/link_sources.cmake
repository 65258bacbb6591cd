list(APPEND AOSAT_INGEST_LINK_SOURCES
  src/cadu_sync.cpp
  src/crc16.cpp
  src/derandomizer.cpp
  src/frame_decoder.cpp
  src/link_decoder.cpp
  src/packet_extractor.cpp
  src/reed_solomon.cpp
)
