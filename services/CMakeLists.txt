foreach(part
    idl
    dds
    playback
    replay
    reconstruction
    aosat
    ingestd
    archiverd
    reconstructd
    checkd
    twind
    consoled
    )
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt")
    add_subdirectory(${part})
  endif()
endforeach()
