# Link-layer tests, one binary per unit (CADU sync, derandomizer, RS, CRC, frames, packets,
# LinkDecoder). They reach the private stage headers in ingest/src; the LinkDecoder and frame
# tests also use the independent emulator encoder and fault injector.
foreach(unit cadu_sync crc16 derandomizer frame_decoder link_decoder packet_extractor reed_solomon)
  aosat_add_test(ingest_${unit}_test SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/${unit}_test.cpp
                 LIBS aosat_ingest aosat_emulator fec::fec)
  target_include_directories(ingest_${unit}_test PRIVATE "${PROJECT_SOURCE_DIR}/ingest/src"
                             "${CMAKE_CURRENT_SOURCE_DIR}")
endforeach()
