# aosat-twind: a thin main over aosat_twind (experiments -> queue -> replays -> TwinObservable).
if(TARGET aosat_replay)
  add_library(aosat_twind twin_daemon.cpp)
  target_include_directories(aosat_twind PUBLIC .)
  target_link_libraries(aosat_twind PUBLIC aosat_dds aosat_replay aosat_products Threads::Threads)
  target_compile_definitions(aosat_twind PRIVATE AOSAT_VERSION="${PROJECT_VERSION}")
  add_executable(aosat-twind main.cpp)
  target_link_libraries(aosat-twind PRIVATE aosat_twind)
endif()
