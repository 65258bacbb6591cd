# The `aosat` command-line tool: one executable, one cmd_NAME.cpp per subcommand (commands.hpp).
# cmd_twin.cpp and cmd_reconstruct.cpp belong to the twin and reconstruct modules: each is
# compiled (and dispatched, via AOSAT_HAVE_*) only when its file and library exist.
add_executable(aosat main.cpp cmd_ingest.cpp cmd_info.cpp cmd_experiments.cpp cmd_plot.cpp
               cmd_check.cpp cmd_anomalies.cpp cmd_report.cpp)
target_link_libraries(aosat PRIVATE aosat_products aosat_checks aosat_plots aosat_report aosat_ingest aosat_common
                      nlohmann_json::nlohmann_json tomlplusplus::tomlplusplus)
target_compile_definitions(aosat PRIVATE AOSAT_VERSION="${PROJECT_VERSION}")

if(TARGET aosat_emulator AND EXISTS "${PROJECT_SOURCE_DIR}/emulator/src/pass_emulator.cpp")
  target_sources(aosat PRIVATE cmd_emulate.cpp)
  target_link_libraries(aosat PRIVATE aosat_emulator)
  target_compile_definitions(aosat PRIVATE AOSAT_HAVE_EMULATOR)
else()
  target_sources(aosat PRIVATE cmd_emulate_missing.cpp)
endif()
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/cmd_twin.cpp" AND TARGET aosat_twin)
  target_sources(aosat PRIVATE cmd_twin.cpp cmd_twin_replay.cpp)
  target_link_libraries(aosat PRIVATE aosat_twin aosat_replay)
  target_compile_definitions(aosat PRIVATE AOSAT_HAVE_TWIN)
endif()
if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/cmd_reconstruct.cpp" AND TARGET aosat_pass_reconstruction)
  target_sources(aosat PRIVATE cmd_reconstruct.cpp)
  target_link_libraries(aosat PRIVATE aosat_pass_reconstruction)
  target_compile_definitions(aosat PRIVATE AOSAT_HAVE_RECONSTRUCT)
endif()
if(TARGET aosat_playback)
  target_sources(aosat PRIVATE cmd_replay.cpp)
  target_link_libraries(aosat PRIVATE aosat_playback)
  target_compile_definitions(aosat PRIVATE AOSAT_HAVE_PLAYBACK)
endif()
