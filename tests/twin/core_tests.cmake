# Twin engine core tests (owner: twin-core). One file per behaviour; fast (seconds each).
set(_twin_core_tests
  binary_collision
  oblique_impact
  energy_conservation
  rotating_frame
  stability
  neighbour_search
  determinism
  walls
  defs
  spin_state
)
foreach(t ${_twin_core_tests})
  aosat_add_test(twin_${t}_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/${t}_test.cpp LIBS aosat_twin)
endforeach()
