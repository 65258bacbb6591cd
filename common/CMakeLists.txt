add_library(aosat_common src/toml_config.cpp)
target_include_directories(aosat_common PUBLIC include)
target_link_libraries(aosat_common PUBLIC tomlplusplus::tomlplusplus Eigen3::Eigen)
