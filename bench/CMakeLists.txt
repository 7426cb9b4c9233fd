# Benchmarks (Google Benchmark). Each target is one executable; run them from a
# Release or RelWithDebInfo build, e.g. `build/bench/eigen_bench`.
find_package(benchmark REQUIRED)

add_executable(eigen_bench eigen_bench.cc)
target_link_libraries(eigen_bench PRIVATE pointmark_core benchmark::benchmark)
target_compile_definitions(eigen_bench PRIVATE
  POINTMARK_DEFAULT_BENCH_CLOUD="${PROJECT_SOURCE_DIR}/tests/fixtures/bunny.ply")

# Identification among >= 1000 assets (core/identify): a plain program that
# prints a Markdown table; its assets are cut from the scenes in ../shared/data.
add_executable(identify_bench identify_bench.cc)
target_include_directories(identify_bench PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(identify_bench PRIVATE pointmark_core)
target_compile_definitions(identify_bench PRIVATE
  POINTMARK_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data")

# Server benchmarks (bench/server_bench.sh): gRPC clients that time Embed and
# load Verify; they need the generated stubs, so only with the service.
if(POINTMARK_BUILD_SERVICE)
  add_executable(embed_timeline embed_timeline.cc)
  target_include_directories(embed_timeline PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(embed_timeline PRIVATE pointmark_proto Threads::Threads)
  add_executable(verify_load verify_load.cc)
  target_include_directories(verify_load PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(verify_load PRIVATE pointmark_proto Threads::Threads)
  # The load test (bench/load_test.sh): mixed Embed/Verify/ListAssets clients,
  # and a filler of 10^6 genuine audit entries for timing VerifyAuditLog.
  add_executable(mixed_load mixed_load.cc)
  target_include_directories(mixed_load PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(mixed_load PRIVATE pointmark_proto Threads::Threads)
  add_executable(audit_fill audit_fill.cc)
  target_link_libraries(audit_fill PRIVATE pointmark_storage)
  # Trace over many copies (bench/trace_bench.sh): N copies of one source.
  add_executable(copies_fill copies_fill.cc)
  target_link_libraries(copies_fill PRIVATE pointmark_storage pointmark_core)
endif()
