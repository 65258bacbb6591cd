# Topic types (aosat_topics.idl) compiled by Cyclone's idlc into C type support at build time
# (Debian's Cyclone has no C++ back end, ../shared/STACK.md). The generated header is
# aosat_topics.h. idlc_generate makes an INTERFACE target carrying the .c file; wrapping it in one
# static library compiles it once, so several libraries linking the types cannot define it twice.
idlc_generate(TARGET aosat_dds_types_gen FILES "${CMAKE_CURRENT_SOURCE_DIR}/aosat_topics.idl"
              DEFAULT_EXTENSIBILITY final)
add_library(aosat_dds_types STATIC)
target_link_libraries(aosat_dds_types PRIVATE aosat_dds_types_gen PUBLIC CycloneDDS::ddsc)
target_include_directories(aosat_dds_types PUBLIC "${CMAKE_CURRENT_BINARY_DIR}")
set_target_properties(aosat_dds_types PROPERTIES POSITION_INDEPENDENT_CODE ON)
