# DEM twin engine core (owner: twin-core): contact kernels, rotating frame, neighbour search,
# walls, integrator and engine. Physics and sources: docs/twin_physics.md.
set(AOSAT_TWIN_CORE_SOURCES
  ${CMAKE_CURRENT_LIST_DIR}/src/spin_state.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/defs.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/contact_kernels.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/chamber.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/kick.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/pair_forces.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/pair_batch.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/neighbour_list.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/walls.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/serialize.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/contacts.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/sleep.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/time_step_check.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/stability_limits.cpp)
# The force loops are the hot path: -O3 and no errno from sqrt (lets the compiler inline and
# vectorise it); portable x86-64 code, no -march, since results must match across machines.
# Optimised builds only (Debug and the sanitizer build stay as configured). Measured:
# bench/results/twin_vs_lammps.txt.
if(NOT AOSAT_SANITIZE AND NOT AOSAT_FUZZ)
  set_source_files_properties(${AOSAT_TWIN_CORE_SOURCES} PROPERTIES COMPILE_OPTIONS
    "$<$<NOT:$<CONFIG:Debug>>:-O3>;$<$<NOT:$<CONFIG:Debug>>:-fno-math-errno>")
else()
  # The sanitizer build is Debug: at -O0 the batched contact loops (pair_batch.cpp) are so slow
  # under ASan that the settling tests ran past their 600 s limit. -O1 keeps every sanitizer
  # check and usable stack traces.
  set_source_files_properties(${AOSAT_TWIN_CORE_SOURCES} PROPERTIES COMPILE_OPTIONS "-O1")
endif()
# The batched contact law (pair_batch.hpp) and the kick (kick.hpp) without FMA contraction, in every build: vector and
# scalar lanes then round alike, so a contact's forces do not depend on its place in a batch.
set_property(SOURCE ${CMAKE_CURRENT_LIST_DIR}/src/pair_batch.cpp ${CMAKE_CURRENT_LIST_DIR}/src/kick.cpp
  APPEND PROPERTY COMPILE_OPTIONS "-ffp-contract=off;-fno-trapping-math")
