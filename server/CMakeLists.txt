# server: pointmark-server, the gRPC front of the escrow. The service classes
# (plain C++, unit-tested without gRPC) and the thin handlers live in
# pointmark_server_lib; main.cc only parses the command line.
find_package(gRPC CONFIG REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json REQUIRED)

add_library(pointmark_server_lib STATIC
  admin_services.cc
  asset_view.cc
  authenticator.cc
  asset_features.cc
  basis_cache.cc
  call_drain.cc
  call_watchdog.cc
  claim_evidence.cc
  config.cc
  embed_service.cc
  grpc_services.cc
  heap_release.cc
  identify_service.cc
  memory_budget.cc
  progress_throttle.cc
  proto_convert.cc
  refusal_audit.cc
  roles.cc
  server_app.cc
  status_convert.cc
  trace_service.cc
  upload.cc
  verify_service.cc
  work_limiter.cc)
target_include_directories(pointmark_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_server_lib
  PUBLIC pointmark_core pointmark_evidence pointmark_report pointmark_storage pointmark_proto gRPC::grpc++ gRPC::grpc++_reflection
         spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads)

add_executable(pointmark-server main.cc)
target_link_libraries(pointmark-server PRIVATE pointmark_server_lib CLI11::CLI11)
