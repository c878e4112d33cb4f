# Each bench/*_bench.cpp is one Google Benchmark program; run them with
# --benchmark_format=json (scripts/bench runs them all and writes JSON under build/bench/).
file(GLOB benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(b ${benches})
  get_filename_component(name ${b} NAME_WE)
  add_executable(${name} ${b})
  target_link_libraries(${name} PRIVATE guise_pipeline guise_eval guise_training benchmark::benchmark)
  target_compile_definitions(${name} PRIVATE GUISE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
