# The DEM twin library. Sources listed explicitly, by part:
#   core_sources.cmake: contact kernels, integrator, rotating frame, neighbour search, walls
#   io_sources.cmake:   scene config, grain generator, H5MD output, checkpoints, LAMMPS data reader
set(AOSAT_TWIN_CORE_SOURCES "")
set(AOSAT_TWIN_IO_SOURCES "")
include(${CMAKE_CURRENT_SOURCE_DIR}/core_sources.cmake OPTIONAL)
include(${CMAKE_CURRENT_SOURCE_DIR}/io_sources.cmake OPTIONAL)
if(AOSAT_TWIN_CORE_SOURCES OR AOSAT_TWIN_IO_SOURCES)
  add_library(aosat_twin ${AOSAT_TWIN_CORE_SOURCES} ${AOSAT_TWIN_IO_SOURCES})
  target_include_directories(aosat_twin PUBLIC include PRIVATE src)
  target_link_libraries(aosat_twin PUBLIC aosat_common aosat_geometry Eigen3::Eigen OpenMP::OpenMP_CXX
                        PRIVATE hdf5::hdf5 hdf5::hdf5_hl)
endif()
