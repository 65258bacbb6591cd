# aosat-consoled (docs/console.md): the web console. aosat_console is the DDS-free logic (the
# bounded model, JSON views, request validation, the HTTP server on cpp-httplib); the daemon
# wires it to DDS and to the catalogue. The front end (web/) is built by web/build.sh from the
# files `npm ci` put in web/node_modules (deploy/install_deps.sh): nothing is fetched here.
find_package(PkgConfig REQUIRED)
pkg_check_modules(CPPHTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)

add_library(aosat_console src/model.cpp src/server.cpp src/settings.cpp src/catalogue_link.cpp)
target_include_directories(aosat_console PUBLIC include)
target_link_libraries(aosat_console PUBLIC aosat_ingest aosat_products aosat_common
                      nlohmann_json::nlohmann_json
                      PRIVATE PkgConfig::CPPHTTPLIB opencv_core opencv_imgcodecs Threads::Threads)

add_library(aosat_consoled console_daemon.cpp)
target_include_directories(aosat_consoled PUBLIC .)
target_link_libraries(aosat_consoled PUBLIC aosat_console aosat_dds_telemetry aosat_products
                      PRIVATE aosat_geometry)
add_executable(aosat-consoled main.cpp)
target_link_libraries(aosat-consoled PRIVATE aosat_consoled)

# The front end: static files copied into the build tree (served with web_root pointing here).
set(AOSAT_CONSOLE_WEB_DIR "${CMAKE_CURRENT_BINARY_DIR}/web" CACHE INTERNAL "")
set(web_sources
  ${CMAKE_CURRENT_SOURCE_DIR}/web/src/index.html
  ${CMAKE_CURRENT_SOURCE_DIR}/web/src/app.js
  ${CMAKE_CURRENT_SOURCE_DIR}/web/src/style.css
  ${CMAKE_CURRENT_SOURCE_DIR}/web/build.sh
  ${CMAKE_CURRENT_SOURCE_DIR}/web/package-lock.json)
add_custom_command(
  OUTPUT ${AOSAT_CONSOLE_WEB_DIR}/index.html
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/web/build.sh ${AOSAT_CONSOLE_WEB_DIR}
  DEPENDS ${web_sources}
  COMMENT "console front end -> ${AOSAT_CONSOLE_WEB_DIR}")
add_custom_target(aosat_console_web ALL DEPENDS ${AOSAT_CONSOLE_WEB_DIR}/index.html)
add_dependencies(aosat-consoled aosat_console_web)
