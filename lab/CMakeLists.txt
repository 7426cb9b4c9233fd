# pointmark-lab: the research CLI (no server): embed, verify, attack, bench.
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
add_library(pointmark_lab_lib STATIC
  collusion_bench.cc
  lab_io.cc
  local_report.cc
  robustness_bench.cc
  wild_bench.cc)
target_include_directories(pointmark_lab_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_lab_lib PUBLIC pointmark_core pointmark_report nlohmann_json::nlohmann_json)
add_executable(pointmark-lab main.cc)
target_link_libraries(pointmark-lab PRIVATE pointmark_lab_lib CLI11::CLI11)
