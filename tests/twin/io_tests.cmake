# Twin I/O tests: one binary per unit under test.
aosat_add_test(twin_lammps_data_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/lammps_data_test.cpp LIBS aosat_twin)
aosat_add_test(twin_grain_generator_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/grain_generator_test.cpp LIBS aosat_twin)
aosat_add_test(twin_h5md_writer_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/h5md_writer_test.cpp LIBS aosat_twin hdf5::hdf5)
aosat_add_test(twin_scene_config_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/scene_config_test.cpp LIBS aosat_twin)
aosat_add_test(twin_checkpoint_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/checkpoint_test.cpp LIBS aosat_twin)
