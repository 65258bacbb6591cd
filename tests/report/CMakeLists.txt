# Tests of report/: one file per unit.
aosat_add_test(report_tests SOURCES report_test.cpp
               LIBS aosat_report aosat_products hdf5::hdf5 hdf5::hdf5_hl)
aosat_add_test(report_series_prep_tests SOURCES series_prep_test.cpp LIBS aosat_report)
target_include_directories(report_series_prep_tests PRIVATE "${PROJECT_SOURCE_DIR}/report/src")
