# Tests of checks/ (docs/checks.md): the config, and the rules end to end on emulated passes with
# each anomaly injected (through the built `aosat`: emulate -> ingest -> check).
aosat_add_test(checks_config_tests SOURCES check_config_test.cpp LIBS aosat_checks aosat_common)
aosat_add_test(checks_field_rules_tests SOURCES field_rules_test.cpp LIBS aosat_checks aosat_products)
aosat_add_test(checks_field_monitor_tests SOURCES field_monitor_test.cpp
               LIBS aosat_checks aosat_products)
aosat_add_test(checks_dictionary_range_tests SOURCES dictionary_range_test.cpp
               LIBS aosat_checks aosat_products)
if(TARGET aosat)
  aosat_add_test(checks_emulated_pass_tests SOURCES emulated_pass_test.cpp
                 LIBS aosat_products nlohmann_json::nlohmann_json)
  target_include_directories(checks_emulated_pass_tests PRIVATE "${PROJECT_SOURCE_DIR}/tests/services")
  target_compile_definitions(checks_emulated_pass_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
  add_dependencies(checks_emulated_pass_tests aosat)
  # The rules without an injection test before (one file per rule, emulator [anomalies] options).
  aosat_add_test(checks_injected_rules_tests
                 SOURCES rs_corrected_test.cpp time_residual_test.cpp pen_force_stroke_test.cpp
                         imu_pair_test.cpp twin_residual_test.cpp
                 LIBS aosat_products nlohmann_json::nlohmann_json)
  target_include_directories(checks_injected_rules_tests PRIVATE "${PROJECT_SOURCE_DIR}/tests/services")
  target_compile_definitions(checks_injected_rules_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
  add_dependencies(checks_injected_rules_tests aosat)
endif()
