# The archive: HDF5 pass product, SQLite catalogue, raw CADU archive (docs/products.md,
# docs/catalogue.md). Consumes ingest's output types only.
add_library(aosat_products
  src/h5util.cpp
  src/pass_product.cpp
  src/pass_archiver.cpp
  src/reconstruct_product.cpp
  src/product_reader.cpp
  src/pass_reader.cpp
  src/time_format.cpp
  src/catalogue.cpp
  src/raw_archive.cpp
  src/pass_tables.cpp
  src/bed_catalogue.cpp
  src/twin_queue.cpp
  src/experiments.cpp
  src/experiment_table.cpp
  src/file_kind.cpp
  src/twin_match.cpp
  src/anomalies.cpp
  src/pass_contents.cpp
  src/experiment_science.cpp
  src/fit_record.cpp
)
target_include_directories(aosat_products PUBLIC include PRIVATE src)
target_link_libraries(aosat_products
  PUBLIC aosat_ingest
  PRIVATE hdf5::hdf5 hdf5::hdf5_hl SQLite::SQLite3 nlohmann_json::nlohmann_json)
