aosat_add_test(reconstruct_spin_smoother_tests SOURCES spin_smoother_test.cpp
               LIBS aosat_reconstruct aosat_geometry)
target_include_directories(reconstruct_spin_smoother_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
aosat_add_test(reconstruct_grains_tests SOURCES grains_test.cpp
               LIBS aosat_reconstruct aosat_geometry)
target_include_directories(reconstruct_grains_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
aosat_add_test(reconstruct_track_metrics_tests SOURCES track_metrics_test.cpp LIBS aosat_reconstruct)
aosat_add_test(reconstruct_laser_profile_tests SOURCES laser_profile_test.cpp
               LIBS aosat_reconstruct aosat_geometry)
target_include_directories(reconstruct_laser_profile_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
if(TARGET aosat_emulator)
  aosat_add_test(reconstruct_emulator_truth_tests SOURCES emulator_truth_test.cpp
                 LIBS aosat_reconstruct aosat_emulator aosat_geometry)
  target_include_directories(reconstruct_emulator_truth_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endif()
aosat_add_test(reconstruct_experiment_science_tests SOURCES experiment_science_test.cpp
               LIBS aosat_reconstruct aosat_geometry)
target_include_directories(reconstruct_experiment_science_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
aosat_add_test(reconstruct_stereo_tests SOURCES stereo_test.cpp LIBS aosat_reconstruct aosat_geometry)
aosat_add_test(reconstruct_sparse_lap_tests SOURCES sparse_lap_test.cpp LIBS aosat_reconstruct)
target_include_directories(reconstruct_sparse_lap_tests PRIVATE ${PROJECT_SOURCE_DIR}/reconstruct/src)
if(TARGET aosat_emulator)
  aosat_add_test(reconstruct_segregation_tests SOURCES segregation_test.cpp
                 LIBS aosat_reconstruct aosat_emulator aosat_geometry)
  target_include_directories(reconstruct_segregation_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  aosat_add_test(reconstruct_tracks3d_tests SOURCES tracks3d_test.cpp
                 LIBS aosat_reconstruct aosat_emulator aosat_geometry)
  target_include_directories(reconstruct_tracks3d_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endif()
