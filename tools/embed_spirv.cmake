# Writes a C++ file that embeds one SPIR-V binary.
#   cmake -DINPUT=x.spv -DOUTPUT=x.cpp -DNAME=function_name -P embed_spirv.cmake
file(READ "${INPUT}" hex HEX)
string(LENGTH "${hex}" length)
math(EXPR bytes "${length} / 2")
math(EXPR remainder "${bytes} % 4")
if(bytes EQUAL 0 OR NOT remainder EQUAL 0)
  message(FATAL_ERROR "${INPUT}: not a SPIR-V binary (${bytes} bytes)")
endif()
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," body "${hex}")
string(REGEX REPLACE "(0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,0x..,)" "\\1\n    " body "${body}")
file(WRITE "${OUTPUT}" "// Generated from ${INPUT} by tools/embed_spirv.cmake; do not edit.
#include <cstring>
#include <vector>

#include \"gpu/embedded_shaders.h\"

namespace canopy::shaders {
namespace {
const unsigned char kBytes[] = {
    ${body}
};
}  // namespace

std::span<const uint32_t> ${NAME}() {
    static const std::vector<uint32_t> words = [] {
        std::vector<uint32_t> w(sizeof(kBytes) / 4);
        std::memcpy(w.data(), kBytes, sizeof(kBytes));
        return w;
    }();
    return words;
}

}  // namespace canopy::shaders
")
