# Link-layer tests, one binary per unit (CADU sync, derandomizer, RS, CRC, frames, packets,
# LinkDecoder). They reach the private stage headers in ingest/src. Only the frame and
# LinkDecoder tests use the independent emulator encoder and fault injector; the others link
# ingest alone (keeps their start-up short under ASan).
foreach(unit cadu_sync crc16 derandomizer frame_decoder link_decoder packet_extractor reed_solomon)
  set(libs aosat_ingest fec::fec)
  if(unit STREQUAL "frame_decoder" OR unit STREQUAL "link_decoder")
    list(APPEND libs aosat_emulator)
  endif()
  aosat_add_test(ingest_${unit}_test SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/${unit}_test.cpp
                 LIBS ${libs})
  target_include_directories(ingest_${unit}_test PRIVATE "${PROJECT_SOURCE_DIR}/ingest/src"
                             "${CMAKE_CURRENT_SOURCE_DIR}")
endforeach()
