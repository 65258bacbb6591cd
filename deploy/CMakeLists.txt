# Installing the ground segment as a station runs it (docs/deploy.md), and its Debian package.
#   cmake --install build [--prefix /opt/aosat]     (DESTDIR=... for a staging root)
#   cd build && cpack -G DEB                          (aosat_<version>_<arch>.deb)
# Layout (what deploy/systemd/*.service expect):
#   /opt/aosat/bin/              aosat and the six daemons
#   /opt/aosat/share/aosat/web/  the console's built front end (consoled.toml web_root)
#   /opt/aosat/share/aosat/configs/  the embedded defaults (dictionary, checks, QoS, ...) for reference
#   /opt/aosat/share/doc/aosat/  docs/ and README.md
#   /etc/aosat/                  one config per daemon + cyclonedds.xml (conffiles: kept on upgrade)
#   /lib/systemd/system/         the units (Debian 12 keeps package units here)
#   /var/lib/aosat/              state (raw archive, products, catalogue, queues, beds), made by the
#                                package's postinst for the `aosat` system user the units run as
include(GNUInstallDirs)

set(AOSAT_INSTALL_CONFDIR "/etc/aosat" CACHE PATH "Where the daemons' configs are installed (absolute)")
set(AOSAT_INSTALL_UNITDIR "/lib/systemd/system" CACHE PATH "Where the systemd units are installed (absolute)")
set(AOSAT_STATE_DIR "/var/lib/aosat" CACHE PATH "The daemons' state directory (the units' StateDirectory)")
# The units name /opt/aosat/bin: the package installs there whatever the build's own prefix is.
set(AOSAT_PACKAGE_PREFIX "/opt/aosat")

set(daemons aosat-ingestd aosat-archiverd aosat-reconstructd aosat-checkd aosat-twind aosat-consoled)
set(installed_programs aosat)
foreach(d ${daemons})
  if(TARGET ${d})
    list(APPEND installed_programs ${d})
  else()
    message(WARNING "deploy: ${d} is not built in this configuration; the install has no ${d}")
  endif()
endforeach()
install(TARGETS ${installed_programs} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The console's front end as services/consoled builds it (the aosat_console_web target, part of ALL).
if(TARGET aosat_console_web)
  install(DIRECTORY "${AOSAT_CONSOLE_WEB_DIR}/" DESTINATION ${CMAKE_INSTALL_DATADIR}/aosat/web
          PATTERN ".build.*" EXCLUDE)
  # web/build.sh writes a placeholder uPlot when `npm ci` was not run: say so where it ships.
  install(CODE "file(SIZE \"${AOSAT_CONSOLE_WEB_DIR}/uPlot.iife.min.js\" uplot_bytes)
    if(uplot_bytes LESS 1024)
      message(WARNING \"the console front end was built without uPlot (npm ci not run in services/consoled/web): its charts will not draw\")
    endif()")
endif()
install(DIRECTORY "${PROJECT_SOURCE_DIR}/configs/" DESTINATION ${CMAKE_INSTALL_DATADIR}/aosat/configs)
install(DIRECTORY "${PROJECT_SOURCE_DIR}/docs/" DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES "${PROJECT_SOURCE_DIR}/README.md" DESTINATION ${CMAKE_INSTALL_DOCDIR})

# Station configs: the daemons' configs of configs/ with their development paths (relative to
# the source tree: ../out/dds, ../deploy, ../out/pki, ../build) made the station's absolute ones,
# so the installed file differs from the one the tests read only in where things are.
set(station_config_dir "${CMAKE_CURRENT_BINARY_DIR}/etc")
set(station_configs)
foreach(name ingestd archiverd reconstructd checkd twind consoled)
  set(src "${PROJECT_SOURCE_DIR}/configs/${name}.toml")
  file(READ "${src}" text)
  string(REPLACE "\"../out/dds/" "\"${AOSAT_STATE_DIR}/" text "${text}")
  string(REPLACE "\"../out/pki/" "\"${AOSAT_INSTALL_CONFDIR}/pki/" text "${text}")
  string(REPLACE "\"../deploy/cyclonedds-loopback.xml\"" "\"${AOSAT_INSTALL_CONFDIR}/cyclonedds.xml\""
                 text "${text}")
  string(REPLACE "\"../build/services/consoled/web\""
                 "\"${AOSAT_PACKAGE_PREFIX}/${CMAKE_INSTALL_DATADIR}/aosat/web\"" text "${text}")
  # The default bed library is ~/.cache/aosat/beds: the aosat user has no home, so its state dir.
  string(REPLACE "bed_library = \"\"" "bed_library = \"${AOSAT_STATE_DIR}/beds\"" text "${text}")
  # One pass after another without editing a config (docs/deploy.md): ingestd numbers each pass
  # by its UTC start second, and every pass gets its own raw archive, product and anomaly ids.
  set(per_pass_edits)
  if(name STREQUAL "ingestd")
    list(APPEND per_pass_edits "pass_id = 1 " "pass_id = \"auto\" "
         "\"${AOSAT_STATE_DIR}/pass.cadu\"" "\"${AOSAT_STATE_DIR}/raw/AOSAT-{pass_id}.cadu\"")
  elseif(name STREQUAL "archiverd" OR name STREQUAL "reconstructd")
    list(APPEND per_pass_edits
         "\"${AOSAT_STATE_DIR}/pass.h5\"" "\"${AOSAT_STATE_DIR}/products/AOSAT-{pass_id}.h5\"")
  endif()
  # A station runs every daemon (the units): the archiver writes reconstructd's /reconstruct and
  # checkd's /anomalies into the product before announcing it final (as deploy/demo_pass_dds.sh).
  if(name STREQUAL "archiverd")
    list(APPEND per_pass_edits "reconstruct_wait_s = 0 " "reconstruct_wait_s = 300 "
         "anomalies_wait_s = 0.0 " "anomalies_wait_s = 120 ")
  endif()
  if(name MATCHES "^(ingestd|archiverd|checkd)$")
    list(APPEND per_pass_edits "pass_name = \"AOSAT-PASS\"" "pass_name = \"AOSAT-{pass_id}\"")
  endif()
  while(per_pass_edits)
    list(POP_FRONT per_pass_edits from to)
    string(FIND "${text}" "${from}" at)
    if(at EQUAL -1)
      message(FATAL_ERROR "deploy/CMakeLists.txt: ${src} has no ${from} to make per pass")
    endif()
    string(REPLACE "${from}" "${to}" text "${text}")
  endwhile()
  if(text MATCHES "\"\\.\\./")
    message(FATAL_ERROR "deploy/CMakeLists.txt: ${src} has a source-tree path this file does not "
                        "map to a station path; add it to the replacements above")
  endif()
  file(CONFIGURE OUTPUT "${station_config_dir}/${name}.toml"
       CONTENT "# Installed by the aosat package from configs/${name}.toml (paths made the station's).\n${text}"
       @ONLY)
  list(APPEND station_configs "${station_config_dir}/${name}.toml")
endforeach()
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             "${PROJECT_SOURCE_DIR}/configs/ingestd.toml" "${PROJECT_SOURCE_DIR}/configs/archiverd.toml"
             "${PROJECT_SOURCE_DIR}/configs/reconstructd.toml" "${PROJECT_SOURCE_DIR}/configs/checkd.toml"
             "${PROJECT_SOURCE_DIR}/configs/twind.toml" "${PROJECT_SOURCE_DIR}/configs/consoled.toml")
install(FILES ${station_configs} DESTINATION "${AOSAT_INSTALL_CONFDIR}")
# One host, loopback, no multicast: the daemons of one station talk over lo (the file's comment
# says how to make it a multi-host one).
install(FILES "${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-loopback.xml" DESTINATION "${AOSAT_INSTALL_CONFDIR}"
        RENAME cyclonedds.xml)
install(FILES "${CMAKE_CURRENT_SOURCE_DIR}/security/make_test_pki.sh"
        DESTINATION ${CMAKE_INSTALL_DATADIR}/aosat/security
        PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)

set(units)
foreach(d ${daemons})
  list(APPEND units "${CMAKE_CURRENT_SOURCE_DIR}/systemd/${d}.service")
endforeach()
install(FILES ${units} DESTINATION "${AOSAT_INSTALL_UNITDIR}")

# ---- The Debian package (CPack DEB) ----
# dpkg-deb needs absolute paths for /etc and /lib: CPACK_SET_DESTDIR makes CPack stage the whole
# install under a DESTDIR, so absolute destinations land in the package, never on this machine.
set(CPACK_SET_DESTDIR ON)
set(CPACK_INSTALL_PREFIX "${AOSAT_PACKAGE_PREFIX}")
set(CPACK_PACKAGE_NAME "aosat")
set(CPACK_PACKAGE_VENDOR "AOSAT+ ground segment")
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "AOSAT+ ground segment: downlink ingest, archive, reconstruction, checks, twin, console")
set(CPACK_PACKAGE_DESCRIPTION
    "The ground station software of the AOSAT+ CubeSat: aosat-ingestd (station TCP -> raw archive\n"
    "-> DDS), aosat-archiverd (HDF5 pass product, SQLite catalogue), aosat-reconstructd,\n"
    "aosat-checkd (anomaly checks), aosat-twind (DEM twin replays) and aosat-consoled (web\n"
    "console), as systemd units running as the aosat user, and the aosat command-line tool.")
string(REPLACE ";" "" CPACK_PACKAGE_DESCRIPTION "${CPACK_PACKAGE_DESCRIPTION}")
set(CPACK_GENERATOR "DEB")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "AOSAT+ ground segment team <ground@aosat.invalid>")
set(CPACK_DEBIAN_PACKAGE_SECTION "science")
set(CPACK_DEBIAN_PACKAGE_PRIORITY "optional")
# The shared libraries the binaries link (HDF5, OpenCV, Cyclone, SQLite, libfec, OpenMP, ...):
# dpkg-shlibdeps reads them off the binaries, so the list cannot drift from the link lines.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# What the binaries need that no link line shows: adduser for the postinst, openssl for
# deploy/security/make_test_pki.sh. (Cyclone's DDS Security plugins, dlopen()ed when
# [dds.security] is enabled, are in libddsc0debian, which dpkg-shlibdeps lists for libddsc.)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser, openssl")
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "systemd, hdf5-tools, sqlite3")
# Package binaries without their debug info (the build tree keeps it): a tenth of the size.
set(CPACK_STRIP_FILES ON)

set(maint_dir "${CMAKE_CURRENT_BINARY_DIR}/debian")
# The archive in /var/lib/aosat and the user are kept on purge: the data are the mission's.
set(AOSAT_UNITS "")
foreach(d ${daemons})
  string(APPEND AOSAT_UNITS " ${d}.service")
endforeach()
string(STRIP "${AOSAT_UNITS}" AOSAT_UNITS)
file(CONFIGURE OUTPUT "${maint_dir}/prerm" CONTENT [=[#!/bin/sh
# aosat prerm: stop the daemons before their binaries go on a remove.
set -e
if [ "$1" = "remove" ] && [ -d /run/systemd/system ]; then
  systemctl stop @AOSAT_UNITS@ || true
  systemctl disable @AOSAT_UNITS@ || true
fi
exit 0
]=] @ONLY)
file(CONFIGURE OUTPUT "${maint_dir}/postinst" CONTENT [=[#!/bin/sh
# aosat postinst: the aosat system user the units run as, and its state directories.
# Idempotent: a second run (reinstall, upgrade, dpkg-reconfigure) changes nothing.
set -e
if [ "$1" = "configure" ]; then
  if ! getent group aosat > /dev/null; then
    addgroup --system aosat
  fi
  if ! getent passwd aosat > /dev/null; then
    adduser --system --ingroup aosat --home @AOSAT_STATE_DIR@ --no-create-home \
      --shell /usr/sbin/nologin --gecos "AOSAT+ ground segment" aosat
  fi
  # State: raw archives, products, catalogues, the twin queue and its bed library.
  install -d -o aosat -g aosat -m 0750 @AOSAT_STATE_DIR@ @AOSAT_STATE_DIR@/beds
  # DDS Security identities go here (deploy/security/make_test_pki.sh); readable by the daemons only.
  install -d -o root -g aosat -m 0750 @AOSAT_INSTALL_CONFDIR@/pki
  if [ -d /run/systemd/system ]; then
    systemctl daemon-reload || true
    # An upgrade: daemons that were running pick up the new binaries; stopped ones stay stopped.
    if [ -n "$2" ]; then
      systemctl try-restart @AOSAT_UNITS@ || true
    fi
  fi
fi
exit 0
]=] @ONLY)
# /etc/aosat/* are conffiles: an upgrade keeps the station's edits (dpkg asks when both changed).
set(conffiles "")
foreach(name ingestd archiverd reconstructd checkd twind consoled)
  string(APPEND conffiles "${AOSAT_INSTALL_CONFDIR}/${name}.toml\n")
endforeach()
string(APPEND conffiles "${AOSAT_INSTALL_CONFDIR}/cyclonedds.xml\n")
file(WRITE "${maint_dir}/conffiles" "${conffiles}")
file(CHMOD "${maint_dir}/postinst" "${maint_dir}/prerm"
     PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA "${maint_dir}/postinst;${maint_dir}/prerm;${maint_dir}/conffiles")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
