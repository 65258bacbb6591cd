# Twin I/O: grain sources (generator, LAMMPS data files, checkpoints), H5MD output, scene configs.
list(APPEND AOSAT_TWIN_IO_SOURCES
  ${CMAKE_CURRENT_LIST_DIR}/src/grain_sample.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/grain_generator.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/lammps_data.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/h5md_writer.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/checkpoint.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/scene_config.cpp
)
