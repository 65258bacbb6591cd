# Tests of products/: one file per unit.
aosat_add_test(products_pass_product_tests SOURCES pass_product_test.cpp product_fixtures.cpp
               LIBS aosat_products hdf5::hdf5 hdf5::hdf5_hl)
aosat_add_test(products_h5py_tests SOURCES product_h5py_test.cpp product_fixtures.cpp
               LIBS aosat_products)
aosat_add_test(products_catalogue_tests SOURCES catalogue_test.cpp LIBS aosat_products SQLite::SQLite3)
aosat_add_test(products_raw_archive_tests SOURCES raw_archive_test.cpp LIBS aosat_products)
aosat_add_test(products_time_format_tests SOURCES time_format_test.cpp LIBS aosat_products)
aosat_add_test(products_experiments_tests SOURCES experiments_test.cpp LIBS aosat_products)
aosat_add_test(products_experiment_table_tests SOURCES experiment_table_test.cpp
               product_fixtures.cpp LIBS aosat_products hdf5::hdf5 SQLite::SQLite3)
aosat_add_test(products_twin_match_tests SOURCES twin_match_test.cpp product_fixtures.cpp
               LIBS aosat_products hdf5::hdf5 hdf5::hdf5_hl)
aosat_add_test(products_anomalies_tests SOURCES anomalies_test.cpp product_fixtures.cpp
               LIBS aosat_products)
aosat_add_test(products_pass_contents_tests SOURCES pass_contents_test.cpp product_fixtures.cpp
               LIBS aosat_products)
aosat_add_test(products_experiment_science_tests SOURCES experiment_science_test.cpp
               LIBS aosat_products hdf5::hdf5 hdf5::hdf5_hl)
aosat_add_test(products_reconstruct_product_tests SOURCES reconstruct_product_test.cpp
               LIBS aosat_products hdf5::hdf5)
aosat_add_test(products_pass_reader_tests SOURCES pass_reader_test.cpp product_fixtures.cpp
               LIBS aosat_products)
aosat_add_test(products_pass_archiver_tests SOURCES pass_archiver_test.cpp product_fixtures.cpp
               LIBS aosat_products SQLite::SQLite3 nlohmann_json::nlohmann_json)
aosat_add_test(products_fit_record_tests SOURCES fit_record_test.cpp product_fixtures.cpp
               LIBS aosat_products)
