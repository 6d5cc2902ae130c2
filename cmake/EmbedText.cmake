# cmake -DINPUT=file -DOUTPUT=header -DNAME=symbol -P EmbedText.cmake
# Writes a header holding the input file as `inline constexpr const char NAME[]` (a raw string):
# how GLSL in .glsl files is embedded at build time.
file(READ "${INPUT}" text)
file(WRITE "${OUTPUT}.tmp" "// Generated from ${INPUT}; do not edit.\n#pragma once\ninline constexpr const char ${NAME}[] = R\"vlight_glsl(${text})vlight_glsl\";\n")
file(RENAME "${OUTPUT}.tmp" "${OUTPUT}")
