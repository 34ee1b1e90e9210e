# libFuzzer targets (CANOPY_FUZZ=ON, clang only; tools/fuzz.sh configures, builds and runs them).
#
# Only the sources the loaders need are compiled, into a small library of
# their own instrumented with -fsanitize=fuzzer-no-link,address,undefined;
# the rest of canopy (Vulkan, Embree) is not built for fuzzing.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "CANOPY_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++-14 "
                      "(Debian packages clang-14 and libclang-rt-14-dev), or use tools/fuzz.sh")
endif()

set(CANOPY_FUZZ_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
# Appended after the sanitizer flags: e.g. -fsanitize-recover=nonnull-attribute to
# fuzz on past a known, not yet fixed finding (with a UBSAN_OPTIONS suppression).
set(CANOPY_FUZZ_EXTRA_FLAGS "" CACHE STRING "Extra compile flags for the fuzz build, after the sanitizer flags")
list(APPEND CANOPY_FUZZ_SANITIZE ${CANOPY_FUZZ_EXTRA_FLAGS})

add_library(canopy_fuzz_lib STATIC
  ${CMAKE_SOURCE_DIR}/src/scene/gltf_loader.cpp
  ${CMAKE_SOURCE_DIR}/src/scene/scene.cpp
  ${CMAKE_SOURCE_DIR}/src/scene/builtin_scenes.cpp
  ${CMAKE_SOURCE_DIR}/src/scene/generators.cpp
  ${CMAKE_SOURCE_DIR}/src/trace/ray_io.cpp
  ${CMAKE_SOURCE_DIR}/src/util/input_file.cpp
  ${CMAKE_SOURCE_DIR}/src/util/output_file.cpp)
target_include_directories(canopy_fuzz_lib PUBLIC ${CMAKE_SOURCE_DIR}/src ${CMAKE_SOURCE_DIR}/shaders ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(canopy_fuzz_lib PUBLIC glm::glm TinyGLTF::TinyGLTF)
target_compile_options(canopy_fuzz_lib PUBLIC -g ${CANOPY_FUZZ_SANITIZE} -ffp-contract=off
                       PRIVATE -fsanitize=fuzzer-no-link -Wall -Wextra)

set(CANOPY_FUZZERS fuzz_scene fuzz_ray_io)
foreach(name ${CANOPY_FUZZERS})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE canopy_fuzz_lib)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer -Wall -Wextra)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer ${CANOPY_FUZZ_SANITIZE})
endforeach()
add_custom_target(canopy_fuzzers DEPENDS ${CANOPY_FUZZERS})
