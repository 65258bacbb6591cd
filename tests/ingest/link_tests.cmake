# Link-layer tests (CADU sync, derandomizer, RS, CRC, frames, packets, LinkDecoder).
# They reach the private stage headers in ingest/src; the LinkDecoder tests also use the
# independent emulator encoder and fault injector.
set(AOSAT_LINK_TEST_INCLUDES "${PROJECT_SOURCE_DIR}/ingest/src" "${CMAKE_CURRENT_SOURCE_DIR}")
foreach(unit link_decoder)
  aosat_add_test(ingest_${unit}_test SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/${unit}_test.cpp
                 LIBS aosat_ingest aosat_emulator fec::fec)
  target_include_directories(ingest_${unit}_test PRIVATE ${AOSAT_LINK_TEST_INCLUDES})
endforeach()
