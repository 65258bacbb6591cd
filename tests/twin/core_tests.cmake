# Twin engine core tests (owner: twin-core). One file per behaviour; fast (seconds each).
set(_twin_core_tests
  binary_collision
  oblique_impact
  energy_conservation
  rotating_frame
  neighbour_search
  determinism
  walls
  defs
  spin_state
  active_region
  rolling_resistance
  sleeping_grains
  golden_state
  extreme_collisions
  stability_limits
)
foreach(t ${_twin_core_tests})
  aosat_add_test(twin_${t}_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/${t}_test.cpp LIBS aosat_twin)
endforeach()
# The batched contact law is private to the engine (twin/src); this test checks it against the
# one-contact reference, so it sees the engine's private headers.
aosat_add_test(twin_pair_batch_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/pair_batch_test.cpp
               LIBS aosat_twin)
target_include_directories(twin_pair_batch_test PRIVATE ${PROJECT_SOURCE_DIR}/twin/src)
# Hertz-Mindlin: impacts through the engine, and the tangential law through the one-contact
# reference (private header) for Mindlin's closed form.
aosat_add_test(twin_hertz_mindlin_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/hertz_mindlin_test.cpp
               LIBS aosat_twin)
target_include_directories(twin_hertz_mindlin_test PRIVATE ${PROJECT_SOURCE_DIR}/twin/src)
# Likewise the kick-drift pass: its flat AVX2 path against its per-grain one.
aosat_add_test(twin_kick_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/kick_test.cpp LIBS aosat_twin)
target_include_directories(twin_kick_test PRIVATE ${PROJECT_SOURCE_DIR}/twin/src)
# The extreme-regime runs (5 x 10,000 steps of 400 grains) take minutes under ASan + UBSan.
add_executable(twin_stability_test ${CMAKE_CURRENT_LIST_DIR}/stability_test.cpp)
target_link_libraries(twin_stability_test PRIVATE Catch2::Catch2WithMain aosat_twin)
catch_discover_tests(twin_stability_test TEST_PREFIX "twin_stability_test:"
                     PROPERTIES TIMEOUT 600 LABELS no_sanitizer)
# Engine::contacts (contacts.cpp) and the time step's restitution check (time_step_check.cpp).
aosat_add_test(twin_contacts_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/contacts_test.cpp LIBS aosat_twin)
aosat_add_test(twin_time_step_check_test SOURCES ${CMAKE_CURRENT_LIST_DIR}/time_step_check_test.cpp
               LIBS aosat_twin)
# Whole scenes at the mission's extremes (a 1e7-step long run among them): tens of seconds,
# minutes under ASan + UBSan (shortened there through AOSAT_UNDER_SANITIZER).
add_executable(twin_extreme_scenes_test ${CMAKE_CURRENT_LIST_DIR}/extreme_scenes_test.cpp)
target_link_libraries(twin_extreme_scenes_test PRIVATE Catch2::Catch2WithMain aosat_twin)
catch_discover_tests(twin_extreme_scenes_test TEST_PREFIX "twin_extreme_scenes_test:"
                     PROPERTIES TIMEOUT 600 LABELS no_sanitizer)
