if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/dds/CMakeLists.txt")
  add_subdirectory(dds)
endif()
