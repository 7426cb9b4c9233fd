# report: what a claim report shows, computed from core's results (the
# pictures' points). Between the method and the evidence layer, so that
# evidence/ stays free of geometry for the thin client.
find_package(nlohmann_json 3 REQUIRED)
add_library(pointmark_report STATIC claim_views.cc)
target_include_directories(pointmark_report PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_report PUBLIC pointmark_core pointmark_evidence
                                              nlohmann_json::nlohmann_json)
