# Reconstruction from downlinked data: spin-state smoother, grain detection and tracking, laser
# bed profiles. Plain inputs (sample arrays, images, geometry); no file formats of other modules.
add_library(aosat_reconstruct
  src/spin_smoother.cpp
  src/grains.cpp
  src/track_metrics.cpp
  src/laser_profile.cpp
  src/image_stats.cpp
  src/experiment_science.cpp
  src/sparse_lap.cpp
  src/stereo.cpp
  src/tracks3d.cpp)
target_include_directories(aosat_reconstruct PUBLIC include ${OpenCV_INCLUDE_DIRS} PRIVATE src)
target_link_libraries(aosat_reconstruct PUBLIC aosat_geometry Eigen3::Eigen ${OpenCV_LIBS})
