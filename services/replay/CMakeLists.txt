# The synchronised twin (docs/twin_replay.md): replays an experiment of a pass product in the DEM
# twin and writes the matched product. Shared by `aosat twin --pass` and the twin daemon.
add_library(aosat_replay
  src/replay.cpp
  src/scene_run.cpp
  src/rehearsal.cpp
  src/presets.cpp
  src/bed_library.cpp
  src/replay_config.cpp
)
target_include_directories(aosat_replay PUBLIC include PRIVATE src)
target_link_libraries(aosat_replay PUBLIC aosat_products aosat_twin PRIVATE aosat_common aosat_geometry)
aosat_embed_text(aosat_replay replay_toml "${PROJECT_SOURCE_DIR}/configs/replay.toml")
