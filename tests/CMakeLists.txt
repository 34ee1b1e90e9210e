# Every test binary runs its Vulkan work under VK_LAYER_KHRONOS_validation
# (CANOPY_VALIDATION=1) and fails on any message it reports.
set(TEST_ENV "CANOPY_VALIDATION=1;XDG_RUNTIME_DIR=${CMAKE_BINARY_DIR}/xdg")
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/xdg)

function(canopy_test name)
  add_executable(${name} ${name}.cpp ${ARGN})
  target_link_libraries(${name} PRIVATE canopy_lib GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    CANOPY_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    CANOPY_BINARY="$<TARGET_FILE:canopy>")
  gtest_discover_tests(${name} PROPERTIES ENVIRONMENT "${TEST_ENV}" DISCOVERY_TIMEOUT 60)
endfunction()

# Every tests/test_*.cpp is a suite (a structure's own is tests/test_<name>.cpp),
# built after the program, which the command-line suites run; test_parity
# also has its test kernel (below), test_view talks to X.
file(GLOB TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(source ${TEST_SOURCES})
  get_filename_component(name ${source} NAME_WE)
  if(NOT name STREQUAL "test_parity")
    canopy_test(${name})
    add_dependencies(${name} canopy)
  endif()
endforeach()

# test_parity: the GLSL twins of the CPU ray-offset and intersection functions
# run by tests/shaders/parity.comp, compiled, validated and embedded like the
# kernels in the root CMakeLists.txt (canopy::shaders::parity()), linked into
# this test only.
set(PARITY_SPV ${CMAKE_BINARY_DIR}/shaders/parity.spv)
set(PARITY_CPP ${CMAKE_BINARY_DIR}/shaders/embedded_parity.cpp)
add_custom_command(
  OUTPUT ${PARITY_SPV}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/shaders
  COMMAND ${GLSLANG_VALIDATOR} -V --target-env vulkan1.2 -I${SHADER_DIR} -I${GENERATED_DIR} -o ${PARITY_SPV} ${CMAKE_CURRENT_SOURCE_DIR}/shaders/parity.comp
  COMMAND ${SPIRV_VAL} --target-env vulkan1.2 ${PARITY_SPV}
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/parity.comp ${SHADER_SOURCES} ${GENERATED_DIR}/structure_layouts.h
  COMMENT "glslangValidator + spirv-val: parity (tests/shaders/parity.comp)"
  VERBATIM)
add_custom_command(
  OUTPUT ${PARITY_CPP}
  COMMAND ${CMAKE_COMMAND} -DINPUT=${PARITY_SPV} -DOUTPUT=${PARITY_CPP} -DNAME=parity -P ${CMAKE_SOURCE_DIR}/tools/embed_spirv.cmake
  DEPENDS ${PARITY_SPV} ${CMAKE_SOURCE_DIR}/tools/embed_spirv.cmake
  VERBATIM)
canopy_test(test_parity ${PARITY_CPP})
target_link_libraries(test_view PRIVATE X11::X11)
