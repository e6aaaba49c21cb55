# One Google Benchmark executable per bench/*_bench.cpp, linked to every layer.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src IN LISTS bench_sources)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ${WAYFINDER_LAYER_TARGETS} benchmark::benchmark
                                        wayfinder_test_paths)
  wayfinder_warnings(${name})
endforeach()
