# The fit library against analytic objectives (fit.hpp), and the ranks layer.
aosat_add_test(fit_tests SOURCES fit_test.cpp objective_test.cpp plan_test.cpp LIBS aosat_fit)
# ranks.hpp: one process here, and under mpirun with 2 and 4 ranks where MPI was found
# (fit/CMakeLists.txt): every rank checks its shared values and its fit against one process.
aosat_add_test(fit_ranks_tests SOURCES ranks_test.cpp LIBS aosat_fit)
find_package(MPI COMPONENTS CXX QUIET)
if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
  foreach(k 2 4)
    add_test(NAME fit_ranks_mpi_${k}
             COMMAND ${MPIEXEC_EXECUTABLE} --allow-run-as-root --oversubscribe -n ${k}
                     $<TARGET_FILE:fit_ranks_tests>)
    set_tests_properties(fit_ranks_mpi_${k} PROPERTIES TIMEOUT 120 LABELS no_sanitizer)
  endforeach()
endif()
