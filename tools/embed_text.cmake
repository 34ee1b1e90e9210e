# Writes a C++ file that embeds one text file as a string.
#   cmake -DINPUT=x.py -DOUTPUT=x.cpp -DNAME=function_name -P embed_text.cmake
file(READ "${INPUT}" hex HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," body "${hex}")
file(WRITE "${OUTPUT}" "// Generated from ${INPUT} by tools/embed_text.cmake; do not edit.
#include <string>

namespace canopy::embedded {
namespace {
const unsigned char kBytes[] = {${body} 0x00};
}  // namespace

std::string ${NAME}() { return std::string(reinterpret_cast<const char*>(kBytes), sizeof(kBytes) - 1); }

}  // namespace canopy::embedded
")
