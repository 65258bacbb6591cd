if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/dds/CMakeLists.txt")
  add_subdirectory(dds)
endif()
if(TARGET aosat_playback)
  add_subdirectory(playback)
endif()

# The replay's fidelity presets (a library unit test; no executable).
if(TARGET aosat_replay)
  aosat_add_test(replay_presets_tests SOURCES replay_presets_test.cpp LIBS aosat_replay)
endif()

# Tests of the `aosat` tool: they run the built executable (its path comes in as AOSAT_EXE).
if(TARGET aosat)
  foreach(t aosat_cli_tests aosat_info_truth_tests aosat_experiments_tests ingest_sigkill_tests)
    if(t STREQUAL "aosat_cli_tests")
      set(src aosat_cli_test.cpp)
    elseif(t STREQUAL "aosat_info_truth_tests")
      set(src aosat_info_truth_test.cpp)
    elseif(t STREQUAL "aosat_experiments_tests")
      set(src aosat_experiments_test.cpp)
    else()
      set(src ingest_sigkill_test.cpp)
    endif()
    aosat_add_test(${t} SOURCES ${src} LIBS aosat_products nlohmann_json::nlohmann_json)
    target_compile_definitions(${t} PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
    add_dependencies(${t} aosat)
  endforeach()
  if(TARGET aosat_twin)
    # `aosat twin` end to end: its HDF5 output read back, compared with the engine it built.
    aosat_add_test(aosat_twin_cli_tests SOURCES aosat_twin_cli_test.cpp LIBS aosat_twin hdf5::hdf5)
    target_compile_definitions(aosat_twin_cli_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
    add_dependencies(aosat_twin_cli_tests aosat)
    # `aosat twin --pass`: emulate, ingest, reconstruct, replay (a bed made and reused). The
    # replay case settles a bed (~10 s here, minutes under ASan): it runs in the normal build.
    aosat_add_test(aosat_twin_replay_tests SOURCES aosat_twin_replay_test.cpp
                   LIBS aosat_products SQLite::SQLite3 hdf5::hdf5)
    target_compile_definitions(aosat_twin_replay_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
    add_dependencies(aosat_twin_replay_tests aosat)
    # The closed loop (docs/twin_replay.md): emulate in twin-driven mode, ingest, reconstruct,
    # replay with the emulator's material and with mu_s +50 % (13 beds settled and run).
    aosat_add_test(aosat_twin_closed_loop_tests SOURCES aosat_twin_closed_loop_test.cpp
                   LIBS aosat_products nlohmann_json::nlohmann_json)
    target_compile_definitions(aosat_twin_closed_loop_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
    add_dependencies(aosat_twin_closed_loop_tests aosat)
    # The replay's clock and missing data: contact onset at the same TAI in telemetry, truth and
    # a replay on the emulator's bed (clock jump, out-of-order playback); a lost stop event and
    # lost IMU/PEN packets marked, not filled.
    aosat_add_test(aosat_twin_sync_tests SOURCES aosat_twin_sync_test.cpp
                   LIBS aosat_products nlohmann_json::nlohmann_json)
    target_compile_definitions(aosat_twin_sync_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
    add_dependencies(aosat_twin_sync_tests aosat)
    # `aosat fit` (docs/fit.md): refusals, recovery of mu_s with a SIGKILL and resume, MPI ranks.
    if(TARGET aosat_fit)
      aosat_add_test(aosat_fit_tests SOURCES aosat_fit_test.cpp
                     LIBS aosat_products SQLite::SQLite3)
      # the MPI case runs where aosat was built with MPI (fit/CMakeLists.txt) and mpirun exists
      find_package(MPI COMPONENTS CXX QUIET)
      set(fit_mpirun "")
      if(MPI_CXX_FOUND AND MPIEXEC_EXECUTABLE)
        set(fit_mpirun "${MPIEXEC_EXECUTABLE}")
      endif()
      target_compile_definitions(aosat_fit_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>"
                                 MPIRUN_EXE="${fit_mpirun}")
      add_dependencies(aosat_fit_tests aosat)
    endif()
    # `aosat emulate --twin-materials`: refusals and the truth file of a twin-driven pass.
    aosat_add_test(aosat_emulate_twin_tests SOURCES aosat_emulate_twin_test.cpp
                   LIBS nlohmann_json::nlohmann_json)
    target_compile_definitions(aosat_emulate_twin_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
    add_dependencies(aosat_emulate_twin_tests aosat)
  endif()
  # `aosat reconstruct` end to end: images-only and lost-camera passes, experiment science
  # against the emulator's truth (five short passes emulated, ingested, reconstructed).
  aosat_add_test(aosat_reconstruct_tests SOURCES aosat_reconstruct_test.cpp
                 LIBS nlohmann_json::nlohmann_json hdf5::hdf5 hdf5::hdf5_hl)
  target_compile_definitions(aosat_reconstruct_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
  add_dependencies(aosat_reconstruct_tests aosat)
  aosat_add_test(aosat_plot_tests SOURCES aosat_plot_test.cpp
                 LIBS aosat_products aosat_plots opencv_imgcodecs)
  target_compile_definitions(aosat_plot_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
  add_dependencies(aosat_plot_tests aosat)
  # `aosat report`: emulate, ingest, reconstruct, a twin run written in; the page and its PNGs.
  aosat_add_test(aosat_report_tests SOURCES aosat_report_test.cpp
                 LIBS aosat_products opencv_imgcodecs)
  target_compile_definitions(aosat_report_tests PRIVATE AOSAT_EXE="$<TARGET_FILE:aosat>")
  add_dependencies(aosat_report_tests aosat)
endif()
if(TARGET aosat_console)
  add_subdirectory(consoled)
endif()
