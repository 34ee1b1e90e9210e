cmake_minimum_required(VERSION 3.25)
project(canopy LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

find_package(Vulkan REQUIRED)
find_package(glm REQUIRED)
find_package(embree 3 REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(TBB REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
find_package(glfw3 REQUIRED)
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
find_package(X11 REQUIRED)
find_program(GLSLANG_VALIDATOR glslangValidator REQUIRED)
find_program(SPIRV_VAL spirv-val REQUIRED)

# --- Sanitizers and fuzzing (see README.md, "Fuzzing and sanitizers"). ---
# CANOPY_SANITIZE: a list such as "address;undefined", applied to everything
# built below (the `asan` preset in CMakePresets.json sets it).
# CANOPY_FUZZ: the libFuzzer targets in fuzz/ (clang only; tools/fuzz.sh).
set(CANOPY_SANITIZE "" CACHE STRING "Sanitizers for every target, e.g. address;undefined")
option(CANOPY_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
if(CANOPY_SANITIZE)
  list(JOIN CANOPY_SANITIZE "," canopy_sanitizers)
  add_compile_options(-fsanitize=${canopy_sanitizers} -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=${canopy_sanitizers})
endif()
if(CANOPY_FUZZ)
  add_subdirectory(fuzz)
endif()
# --- End of sanitizers and fuzzing. ---

# --- Shaders: compiled at build time, validated by spirv-val, embedded. ---
set(SHADER_DIR ${CMAKE_SOURCE_DIR}/shaders)
file(GLOB_RECURSE SHADER_SOURCES CONFIGURE_DEPENDS ${SHADER_DIR}/*.glsl ${SHADER_DIR}/*.h)
# Each entry is NAME[:SOURCE:DEFINE[,DEFINE...]]: kernel NAME compiled from
# SOURCE.comp with -DDEFINE each (the by-address variants, shaders/layout.h
# says why; the contracted ones, without `precise`, src/accel/accuracy.h; the
# speculative BVH walks, which need subgroup votes, shaders/traverse_bvh.glsl).
set(KERNELS camera trace_bvh trace_grid shade resolve finish_image sort_rays
    trace_bvh_by_address:trace_bvh:CANOPY_BY_ADDRESS
    trace_grid_by_address:trace_grid:CANOPY_BY_ADDRESS
    shade_by_address:shade:CANOPY_BY_ADDRESS
    trace_bvh_contracted:trace_bvh:CANOPY_CONTRACTED
    trace_grid_contracted:trace_grid:CANOPY_CONTRACTED
    trace_bvh_contracted_by_address:trace_bvh:CANOPY_BY_ADDRESS,CANOPY_CONTRACTED
    trace_grid_contracted_by_address:trace_grid:CANOPY_BY_ADDRESS,CANOPY_CONTRACTED
    trace_bvh_speculative:trace_bvh:CANOPY_SPECULATIVE
    trace_bvh_by_address_speculative:trace_bvh:CANOPY_BY_ADDRESS,CANOPY_SPECULATIVE
    trace_bvh_contracted_speculative:trace_bvh:CANOPY_CONTRACTED,CANOPY_SPECULATIVE
    trace_bvh_contracted_by_address_speculative:trace_bvh:CANOPY_BY_ADDRESS,CANOPY_CONTRACTED,CANOPY_SPECULATIVE)
set(EMBEDDED_SOURCES)
foreach(entry ${KERNELS})
  string(REPLACE ":" ";" parts "${entry}")
  list(GET parts 0 kernel)
  list(LENGTH parts nparts)
  set(source ${kernel})
  set(defines)
  if(nparts GREATER 1)
    list(GET parts 1 source)
    list(GET parts 2 define_list)
    string(REPLACE "," ";" define_list "${define_list}")
    foreach(define ${define_list})
      list(APPEND defines -D${define})
    endforeach()
  endif()
  set(spv ${CMAKE_BINARY_DIR}/shaders/${kernel}.spv)
  set(cpp ${CMAKE_BINARY_DIR}/shaders/embedded_${kernel}.cpp)
  # vulkan1.2: vulkan1.3 would emit LocalSizeId, which needs maintenance4.
  add_custom_command(
    OUTPUT ${spv}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/shaders
    COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.2 ${defines} -I${SHADER_DIR} -o ${spv} ${SHADER_DIR}/${source}.comp
    COMMAND ${SPIRV_VAL} --target-env vulkan1.2 ${spv}
    DEPENDS ${SHADER_DIR}/${source}.comp ${SHADER_SOURCES}
    COMMENT "glslangValidator + spirv-val: ${kernel} (${source}.comp ${defines})"
    VERBATIM)
  add_custom_command(
    OUTPUT ${cpp}
    COMMAND ${CMAKE_COMMAND} -DINPUT=${spv} -DOUTPUT=${cpp} -DNAME=${kernel} -P ${CMAKE_SOURCE_DIR}/tools/embed_spirv.cmake
    DEPENDS ${spv} ${CMAKE_SOURCE_DIR}/tools/embed_spirv.cmake
    VERBATIM)
  list(APPEND EMBEDDED_SOURCES ${cpp})
endforeach()

# --- The library every program and test shares. ---
add_library(canopy_lib STATIC
  src/scene/scene.cpp
  src/scene/gltf_loader.cpp
  src/scene/builtin_scenes.cpp
  src/scene/generators.cpp
  src/accel/sah/sah_builder.cpp
  src/accel/lbvh/lbvh_builder.cpp
  src/accel/lbvh/morton.cpp
  src/accel/lbvh/radix_sort.cpp
  src/accel/lbvh/karras_tree.cpp
  src/accel/lbvh/sah_top.cpp
  src/accel/grid/grid_builder.cpp
  src/accel/grid/grid_traversal.cpp
  src/accel/bvh/flat_bvh.cpp
  src/accel/bvh/bvh_traversal.cpp
  src/accel/stats.cpp
  src/accel/structure.cpp
  src/accel/accuracy.cpp
  src/verify/oracle.cpp
  src/verify/verify.cpp
  src/verify/tracers.cpp
  src/verify/cases_geometry.cpp
  src/verify/cases_secondary.cpp
  src/gpu/context.cpp
  src/gpu/buffer.cpp
  src/gpu/pipeline.cpp
  src/trace/tracer.cpp
  src/trace/gpu_tracer.cpp
  src/trace/embree_tracer.cpp
  src/trace/embree_bvh.cpp
  src/trace/cpu_tracer.cpp
  src/trace/ray_io.cpp
  src/trace/compare.cpp
  src/trace/ray_order.cpp
  src/render/effects.cpp
  src/render/renderer.cpp
  src/render/image_io.cpp
  src/view/camera_control.cpp
  src/view/overlay_geometry.cpp
  src/view/heatmap.cpp
  src/util/output_file.cpp
  src/bench/bench.cpp
  src/bench/accuracy_sweep.cpp
  src/bench/one_wave.cpp
  ${EMBEDDED_SOURCES})
target_include_directories(canopy_lib PUBLIC ${CMAKE_SOURCE_DIR}/src ${SHADER_DIR})
target_link_libraries(canopy_lib PUBLIC Vulkan::Vulkan glm::glm embree TinyGLTF::TinyGLTF TBB::tbb PkgConfig::STB)
# -Wno-missing-field-initializers: Vulkan structs are written {VK_STRUCTURE_TYPE_...}, the rest zero.
# -ffp-contract=off: no FMA contraction, so the CPU reference matches the GLSL (which uses `precise`) bit for bit.
target_compile_options(canopy_lib PUBLIC -Wall -Wextra -Wno-missing-field-initializers -ffp-contract=off)

# The bench's plot script, embedded so that `canopy bench --plot` runs from anywhere.
set(PLOT_CPP ${CMAKE_BINARY_DIR}/embedded_plot_bench.cpp)
add_custom_command(
  OUTPUT ${PLOT_CPP}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${CMAKE_SOURCE_DIR}/tools/plot_bench.py -DOUTPUT=${PLOT_CPP} -DNAME=plot_bench_py
          -P ${CMAKE_SOURCE_DIR}/tools/embed_text.cmake
  DEPENDS ${CMAKE_SOURCE_DIR}/tools/plot_bench.py ${CMAKE_SOURCE_DIR}/tools/embed_text.cmake
  VERBATIM)

add_executable(canopy
  src/app/main.cpp
  src/app/render.cpp
  src/app/trace.cpp
  src/app/stats.cpp
  src/app/bench.cpp
  src/app/verify.cpp
  src/app/view.cpp
  ${PLOT_CPP})
# The desktop viewer: GLFW, a Vulkan swapchain and Dear ImGui (Debian's
# libimgui-dev, whose static library carries the GLFW and Vulkan backends).
add_library(canopy_view STATIC src/view/viewer.cpp)
target_link_libraries(canopy_view PUBLIC canopy_lib glfw PkgConfig::IMGUI)

target_link_libraries(canopy PRIVATE canopy_lib canopy_view CLI11::CLI11)

# --- Tests ---
enable_testing()
include(GoogleTest)
add_subdirectory(tests)
