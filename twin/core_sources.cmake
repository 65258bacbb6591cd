# DEM twin engine core (owner: twin-core): contact kernels, rotating frame, neighbour search,
# walls, integrator and engine. Physics and sources: docs/twin_physics.md.
set(AOSAT_TWIN_CORE_SOURCES
  ${CMAKE_CURRENT_LIST_DIR}/src/spin_state.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/defs.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/contact_kernels.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/chamber.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/engine.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/neighbour_list.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/walls.cpp
  ${CMAKE_CURRENT_LIST_DIR}/src/serialize.cpp)
# The force loops are the hot path: -O3 and no errno from sqrt (lets the compiler inline and
# vectorise it); portable x86-64 code, no -march, since results must match across machines.
if(NOT AOSAT_SANITIZE AND NOT AOSAT_FUZZ)
  set_source_files_properties(${AOSAT_TWIN_CORE_SOURCES} PROPERTIES COMPILE_OPTIONS "-O3;-fno-math-errno")
endif()
