# Tests of services/consoled: the model and the HTTP server in-process (no DDS), and the browser
# tests (node + puppeteer-core driving Debian's chromium) against aosat-consoled fed by
# `aosat replay` (console_browser_test.mjs).
aosat_add_test(console_model_tests SOURCES console_model_test.cpp
               LIBS aosat_console opencv_core opencv_imgcodecs)
aosat_add_test(console_catalogue_link_tests SOURCES console_catalogue_link_test.cpp
               LIBS aosat_console aosat_products)
aosat_add_test(console_server_tests SOURCES console_server_test.cpp
               LIBS aosat_console PkgConfig::CPPHTTPLIB)
# The browser test: node + puppeteer-core (services/consoled/web/node_modules, npm ci) driving
# /usr/bin/chromium. Exit 77 = skipped (no chromium or puppeteer-core, and CI is not "true").
# Screenshots and console_browser_metrics.json go to Testing/console_artefacts.
find_program(AOSAT_NODE node)
if(AOSAT_NODE AND TARGET aosat AND TARGET aosat-consoled)
  add_test(NAME console_browser_test
           COMMAND ${AOSAT_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/console_browser_test.mjs
                   ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                   ${PROJECT_BINARY_DIR}/Testing/console_artefacts)
  set_tests_properties(console_browser_test PROPERTIES TIMEOUT 300 SKIP_RETURN_CODE 77
                       LABELS "no_sanitizer;browser")
endif()
