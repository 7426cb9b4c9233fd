# base: what every layer needs and nothing of the method: Status/Result,
# progress and cancellation, the worker pool, the CRC-32 of our formats.
# Depends on no other target of ours.
add_library(pointmark_base STATIC
  cpu_count.cc
  crc32.cc
  parallel.cc
  status.cc)
target_include_directories(pointmark_base PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_base PUBLIC Threads::Threads PRIVATE ZLIB::ZLIB)
