# Benchmarks (Google Benchmark). Each target is one executable; run them from a
# Release or RelWithDebInfo build, e.g. `build/bench/eigen_bench`.
find_package(benchmark REQUIRED)

add_executable(eigen_bench eigen_bench.cc)
target_link_libraries(eigen_bench PRIVATE pointmark_core benchmark::benchmark)
target_compile_definitions(eigen_bench PRIVATE
  POINTMARK_DEFAULT_BENCH_CLOUD="${PROJECT_SOURCE_DIR}/../shared/data/bunny.ply")
