add_library(aosat_geometry src/geometry.cpp)
target_include_directories(aosat_geometry PUBLIC include)
target_link_libraries(aosat_geometry PUBLIC Eigen3::Eigen PRIVATE aosat_common)
aosat_embed_text(aosat_geometry geometry_toml "${PROJECT_SOURCE_DIR}/configs/geometry.toml")
