# ingest, I/O layer: byte sources (file, FIFO, TCP client) that feed the receive chain.
list(APPEND AOSAT_INGEST_IO_SOURCES
  src/byte_source.cpp
)
