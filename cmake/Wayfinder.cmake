# Helpers shared by every layer.

# Warnings as errors on our own targets only.
function(wayfinder_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Werror)
endfunction()

# wayfinder_layer(<layer> [SOURCES ...] DEPS ... [PRIVATE_DEPS ...])
# Declares library wayfinder_<layer> (alias wayfinder::<layer>) from src/<layer>;
# without SOURCES it takes every src/<layer>/*.cpp.
function(wayfinder_layer layer)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  if(NOT ARG_SOURCES)
    file(GLOB ARG_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/src/${layer}/*.cpp)
  endif()
  add_library(wayfinder_${layer} STATIC ${ARG_SOURCES})
  add_library(wayfinder::${layer} ALIAS wayfinder_${layer})
  target_include_directories(wayfinder_${layer} PUBLIC ${CMAKE_SOURCE_DIR}/include)
  target_link_libraries(wayfinder_${layer} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  wayfinder_warnings(wayfinder_${layer})
endfunction()

# The checkout's paths for tests and benchmarks (tests/wf_paths.h), in one generated file
# so that no other object carries an absolute path (ccache then shares them between
# worktrees). Called once, after the wayfinder executable is declared.
function(wayfinder_test_paths)
  file(GENERATE OUTPUT ${CMAKE_BINARY_DIR}/wf_paths.cpp CONTENT
"#include \"wf_paths.h\"
namespace wayfinder::test {
const char* const kSourceDir = \"${CMAKE_SOURCE_DIR}\";
const char* const kBinaryDir = \"${CMAKE_BINARY_DIR}\";
const char* const kWayfinderExe = \"$<TARGET_FILE:wayfinder>\";
}  // namespace wayfinder::test
")
  add_library(wayfinder_test_paths STATIC ${CMAKE_BINARY_DIR}/wf_paths.cpp)
  target_include_directories(wayfinder_test_paths PUBLIC ${CMAKE_SOURCE_DIR}/tests)
endfunction()

# One GoogleTest executable per layer: every tests/<layer>/*_test.cpp, plus
# tests/<layer>/CMakeLists.txt when a layer needs more (extra libraries).
function(wayfinder_layer_tests layer)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/${layer}/*_test.cpp)
  if(NOT sources)
    return()
  endif()
  add_executable(test_${layer} ${sources})
  target_link_libraries(test_${layer} PRIVATE wayfinder::${layer} GTest::gtest GTest::gtest_main
                                              GTest::gmock)
  target_link_libraries(test_${layer} PRIVATE wayfinder_test_paths)
  wayfinder_warnings(test_${layer})
  if(EXISTS ${CMAKE_SOURCE_DIR}/tests/${layer}/CMakeLists.txt)
    include(${CMAKE_SOURCE_DIR}/tests/${layer}/CMakeLists.txt)
  endif()
  gtest_discover_tests(test_${layer} WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                       DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()
