# The ingest library. Sources are listed explicitly, by layer:
#   link_sources.cmake: CADU sync, derandomizer, RS, frame decoder, packet extraction
#   app_sources.cmake:  dictionary, packet decoding, images, time correlation, duplicates
#   io_sources.cmake:   byte sources (file, TCP) feeding the chain
set(AOSAT_INGEST_LINK_SOURCES "")
set(AOSAT_INGEST_APP_SOURCES "")
set(AOSAT_INGEST_IO_SOURCES "")
include(${CMAKE_CURRENT_SOURCE_DIR}/link_sources.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/app_sources.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/io_sources.cmake OPTIONAL)
add_library(aosat_ingest ${AOSAT_INGEST_LINK_SOURCES} ${AOSAT_INGEST_APP_SOURCES}
            ${AOSAT_INGEST_IO_SOURCES})
target_include_directories(aosat_ingest PUBLIC include PRIVATE src)
target_link_libraries(aosat_ingest PUBLIC aosat_common PRIVATE fec::fec)
if(EXISTS "${PROJECT_SOURCE_DIR}/configs/telemetry_dictionary.toml")
  aosat_embed_text(aosat_ingest telemetry_dictionary_toml
                   "${PROJECT_SOURCE_DIR}/configs/telemetry_dictionary.toml")
endif()
