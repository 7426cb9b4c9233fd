# pointmark: the thin command-line client. It speaks gRPC only and carries no
# watermarking code: it must never link pointmark_core. It links pointmark_evidence
# (no geometry) to check claim reports offline.
find_package(gRPC CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3 CONFIG REQUIRED)

add_library(pointmark_client_lib STATIC
  admin_commands.cc
  channel.cc
  client_config.cc
  exit_code.cc
  file_transfer.cc
  health_command.cc
  interrupt.cc
  progress_reporter.cc
  proto_json.cc
  watermark_commands.cc)
target_include_directories(pointmark_client_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_client_lib
  PUBLIC pointmark_proto gRPC::grpc++ CLI11::CLI11 nlohmann_json::nlohmann_json
  PRIVATE pointmark_evidence OpenSSL::Crypto Threads::Threads)

add_executable(pointmark main.cc)
target_link_libraries(pointmark PRIVATE pointmark_client_lib)
install(TARGETS pointmark RUNTIME DESTINATION bin)
