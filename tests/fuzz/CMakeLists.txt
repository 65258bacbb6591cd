# libFuzzer targets (clang, -DAOSAT_FUZZ=ON: every library is then built with
# -fsanitize=fuzzer-no-link,address,undefined). Run: tests/fuzz/run_fuzzers.sh <build-dir> <s>.
set(AOSAT_FUZZ_TARGETS fuzz_link_chain fuzz_frame_chain)
foreach(target ${AOSAT_FUZZ_TARGETS})
  add_executable(${target} ${target}.cpp)
  target_link_libraries(${target} PRIVATE aosat_ingest aosat_emulator)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
# Regenerates the committed seed corpus (tests/fuzz/corpus/); not needed to run the fuzzers.
add_executable(fuzz_make_seed_corpus make_seed_corpus.cpp)
target_link_libraries(fuzz_make_seed_corpus PRIVATE aosat_emulator)
add_custom_target(aosat_fuzz_targets DEPENDS ${AOSAT_FUZZ_TARGETS})
