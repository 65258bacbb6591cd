# Automated anomaly checks of a pass product (docs/checks.md): rules from configs/checks.toml
# (embedded), evaluated on products/ typed reads. Knows nothing of DDS.
add_library(aosat_checks
  src/check_config.cpp
  src/run_checks.cpp
  src/field_monitor.cpp
)
target_include_directories(aosat_checks PUBLIC include PRIVATE src)
target_link_libraries(aosat_checks PUBLIC aosat_products PRIVATE aosat_common)
aosat_embed_text(aosat_checks checks_toml "${PROJECT_SOURCE_DIR}/configs/checks.toml")
