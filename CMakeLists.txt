cmake_minimum_required(VERSION 3.25)
# C is enabled because idlc generates C type-support files (see ../shared/STACK.md).
project(aosat VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
# Where a station has it (deploy/systemd/*.service name /opt/aosat/bin; docs/deploy.md).
if(CMAKE_INSTALL_PREFIX_INITIALIZED_TO_DEFAULT)
  set(CMAKE_INSTALL_PREFIX "/opt/aosat" CACHE PATH "Install prefix" FORCE)
endif()

option(AOSAT_SANITIZE "Build everything with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(AOSAT_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
option(AOSAT_BUILD_TESTS "Build the Catch2 test suite" ON)
option(AOSAT_BUILD_BENCH "Build the benchmarks in bench/" ON)

add_compile_options(-Wall -Wextra -Wpedantic)
if(AOSAT_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()
if(AOSAT_FUZZ)
  # Every library is instrumented for coverage so libFuzzer can explore the whole decode chain.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Dependencies: Debian packages only, installed by deploy/install_deps.sh.
find_package(Threads REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C CXX HL)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs video features2d calib3d)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(SQLite3 REQUIRED)
find_package(CycloneDDS REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_library(FEC_LIBRARY fec REQUIRED)
find_path(FEC_INCLUDE_DIR fec.h REQUIRED)
add_library(fec::fec UNKNOWN IMPORTED)
set_target_properties(fec::fec PROPERTIES IMPORTED_LOCATION "${FEC_LIBRARY}"
                                          INTERFACE_INCLUDE_DIRECTORIES "${FEC_INCLUDE_DIR}")

include(cmake/EmbedText.cmake)

# Where the embedded defaults (configs/) live, for tools run from the build tree.
set(AOSAT_CONFIG_DIR "${CMAKE_CURRENT_SOURCE_DIR}/configs")

# Libraries, in the order data flows: ingest -> reconstruct -> twin -> products.
# Each folder is one library (or, for services/, the daemons and the `aosat` tool over them).
foreach(module common geometry ingest emulator reconstruct twin products fit checks plots report services)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt")
    add_subdirectory(${module})
  endif()
endforeach()

# Install rules and the Debian package (docs/deploy.md).
add_subdirectory(deploy)

if(AOSAT_BUILD_TESTS)
  find_package(Catch2 REQUIRED)
  include(CTest)
  include(Catch)
  add_subdirectory(tests)
endif()
if(AOSAT_FUZZ AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/tests/fuzz/CMakeLists.txt")
  add_subdirectory(tests/fuzz)
endif()
if(AOSAT_BUILD_BENCH)
  add_subdirectory(bench)
endif()
