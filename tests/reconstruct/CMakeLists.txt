aosat_add_test(reconstruct_spin_smoother_tests SOURCES spin_smoother_test.cpp
               LIBS aosat_reconstruct aosat_geometry)
target_include_directories(reconstruct_spin_smoother_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
