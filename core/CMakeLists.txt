# core: the watermarking method, one target per stage, no gRPC.
# Dependencies run one way: geometry <- {io, spectral, extract, attacks} <- core,
# and extract <- identify <- core.
add_subdirectory(geometry)
add_subdirectory(io)
add_subdirectory(spectral)
add_subdirectory(extract)
add_subdirectory(identify)
add_subdirectory(attacks)

find_package(nlohmann_json 3 REQUIRED)
# The pipeline itself: patching, the patch basis, key-derived bits and signs,
# modulation, Embed and Verify, the escrow record and the JSON schema.
add_library(pointmark_core STATIC
  embed.cc
  modulation.cc
  patch_basis.cc
  patching.cc
  record_io.cc
  report_json.cc
  verify.cc
  watermark_bits.cc)
target_include_directories(pointmark_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_core
  PUBLIC pointmark_base pointmark_geometry pointmark_io pointmark_spectral pointmark_extract
         pointmark_identify pointmark_attacks nlohmann_json::nlohmann_json
  PRIVATE OpenSSL::Crypto)
