# The Debian package of this build (deploy/CMakeLists.txt): cpack into a TempDir, its contents read
# with dpkg-deb (debian_package_test.cpp). Needs cpack and dpkg-deb (Debian); 26-75 s on 2 busy cores, mostly
# stripping and compressing the binaries; skipped under ASan (it would package ASan builds).
find_program(AOSAT_DPKG_DEB dpkg-deb)
if(NOT AOSAT_DPKG_DEB)
  message(STATUS "tests/deploy: no dpkg-deb, the Debian package test is not registered")
  return()
endif()
add_executable(debian_package_tests debian_package_test.cpp)
target_link_libraries(debian_package_tests PRIVATE Catch2::Catch2WithMain)
target_include_directories(debian_package_tests PRIVATE "${PROJECT_SOURCE_DIR}/tests/support")
target_compile_definitions(debian_package_tests PRIVATE
  AOSAT_CPACK="${CMAKE_CPACK_COMMAND}"
  AOSAT_BINARY_DIR="${PROJECT_BINARY_DIR}"
  AOSAT_VERSION="${PROJECT_VERSION}")
# What the package holds must be built before it is packaged.
foreach(t aosat aosat-ingestd aosat-archiverd aosat-reconstructd aosat-checkd aosat-twind aosat-consoled)
  if(TARGET ${t})
    add_dependencies(debian_package_tests ${t})
  endif()
endforeach()
# One process for both cases: they share one cpack run (the slow part).
add_test(NAME debian_package_test COMMAND debian_package_tests)
set_tests_properties(debian_package_test PROPERTIES TIMEOUT 300 LABELS "no_sanitizer;deploy")

# The package installed with dpkg -i in a throwaway root (overlay over /, chroot, private mount,
# network and PID namespaces: install_and_run_passes.sh) and two passes run there with the
# installed programs, configs and user (debian_install_pass_test.cpp). Needs root, unshare and
# an overlay mount, else it says why and passes; 36-65 s on 2 busy cores (cpack ~20 s, the two
# passes ~18 s alone).
add_executable(debian_install_pass_tests debian_install_pass_test.cpp)
target_link_libraries(debian_install_pass_tests PRIVATE Catch2::Catch2WithMain aosat_products)
target_include_directories(debian_install_pass_tests PRIVATE "${PROJECT_SOURCE_DIR}/tests/support")
target_compile_definitions(debian_install_pass_tests PRIVATE
  AOSAT_CPACK="${CMAKE_CPACK_COMMAND}"
  AOSAT_BINARY_DIR="${PROJECT_BINARY_DIR}"
  AOSAT_DEPLOY_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
foreach(t aosat aosat-ingestd aosat-archiverd aosat-reconstructd aosat-checkd aosat-twind aosat-consoled)
  if(TARGET ${t})
    add_dependencies(debian_install_pass_tests ${t})
  endif()
endforeach()
add_test(NAME debian_install_pass_test COMMAND debian_install_pass_tests)
set_tests_properties(debian_install_pass_test PROPERTIES TIMEOUT 400 LABELS "no_sanitizer;deploy")
