# Twin benchmark: particle-steps per second on the LAMMPS peer scene (../shared/bench/lammps).
# Run with bench/run_twin_bench.sh (side by side with LAMMPS); never a CTest test.
if(TARGET aosat_twin)
  add_executable(twin_bench twin_bench.cpp)
  target_link_libraries(twin_bench PRIVATE aosat_twin)
endif()
