# The spacecraft emulator library. Sources listed explicitly, by part:
#   link_sources.cmake: link encoder (packets -> frames -> RS -> randomizer -> CADUs), fault injection
#   app_sources.cmake:  instruments, packet encoders per APID, pass scheduler, image rendering, truth
set(AOSAT_EMULATOR_LINK_SOURCES "")
set(AOSAT_EMULATOR_APP_SOURCES "")
include(${CMAKE_CURRENT_SOURCE_DIR}/link_sources.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/app_sources.cmake OPTIONAL)
if(AOSAT_EMULATOR_LINK_SOURCES OR AOSAT_EMULATOR_APP_SOURCES)
  add_library(aosat_emulator ${AOSAT_EMULATOR_LINK_SOURCES} ${AOSAT_EMULATOR_APP_SOURCES})
  target_include_directories(aosat_emulator PUBLIC include PRIVATE src)
  target_link_libraries(aosat_emulator PUBLIC aosat_common aosat_geometry Eigen3::Eigen
                        PRIVATE fec::fec ${OpenCV_LIBS})
  target_include_directories(aosat_emulator PRIVATE ${OpenCV_INCLUDE_DIRS})
endif()
