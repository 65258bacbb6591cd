file(READ "${IN}" content HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${content}")
file(WRITE "${OUT}" "// Generated from ${IN}; do not edit.\nnamespace aosat::embedded {\nstatic const char ${SYMBOL}_data[] = {${bytes} 0x00};\nextern const char* const ${SYMBOL} = ${SYMBOL}_data;\n}\n")
