# Material-parameter fit (docs/fit.md): objective, NLopt BOBYQA, quadratic uncertainty, plan,
# and the MPI ranks that share an evaluation's ensemble. Knows nothing of DDS, files or the twin.
find_package(NLopt REQUIRED)
find_package(MPI COMPONENTS CXX)  # optional: without it a fit runs in one process
add_library(aosat_fit src/fit.cpp src/ranks.cpp)
target_include_directories(aosat_fit PUBLIC include PRIVATE src)
target_link_libraries(aosat_fit PUBLIC Eigen3::Eigen PRIVATE NLopt::nlopt)
if(MPI_CXX_FOUND)
  target_link_libraries(aosat_fit PRIVATE MPI::MPI_CXX)
  target_compile_definitions(aosat_fit PRIVATE AOSAT_FIT_HAVE_MPI)
  message(STATUS "aosat_fit: MPI ${MPI_CXX_VERSION} (mpirun -n K aosat fit)")
else()
  message(STATUS "aosat_fit: no MPI, fits run in one process")
endif()
