# Google Benchmark timings of the public API (not tests: nothing here is asserted or run by
# ctest). Run: build/benchmark/dvs_timings [--benchmark_filter=Learn]. `dvs bench` measures
# the paper's Table III with its own JSON keys.
find_package(benchmark QUIET)
if(NOT benchmark_FOUND)
  message(STATUS "Google Benchmark not found: benchmark/ is not built")
  return()
endif()
add_executable(dvs_timings timings.cpp)
target_link_libraries(dvs_timings PRIVATE dvs_core benchmark::benchmark)
