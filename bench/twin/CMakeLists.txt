# Twin benchmarks, run on demand, never as CTest tests:
#   twin_bench:          particle-steps/s on the LAMMPS peer scene (bench/run_twin_bench.sh runs it
#                        side by side with LAMMPS and writes bench/results/twin_vs_lammps.txt)
#   twin_fidelity_bench: cost and error of the fidelity knobs (bench/results/twin_fidelity.txt)
#   twin_sleep_bench:    a corner push with and without sleeping grains (bench/results/twin_sleep_corner.txt)
if(TARGET aosat_twin)
  add_executable(twin_bench twin_bench.cpp)
  target_link_libraries(twin_bench PRIVATE aosat_twin)
  add_executable(twin_fidelity_bench fidelity_bench.cpp)
  target_link_libraries(twin_fidelity_bench PRIVATE aosat_twin)
  add_executable(twin_sleep_bench sleep_bench.cpp)
  target_link_libraries(twin_sleep_bench PRIVATE aosat_twin)
endif()
