# identify: ranks the escrowed assets a suspect may come from (asset
# signatures of FPFH descriptors, a pooled kd-tree index, voting and
# geometric verification). Depends on extract (FPFH), geometry and base.
add_library(pointmark_identify STATIC
  asset_index.cc
  asset_signature.cc
  describe.cc
  kd_forest.cc)
target_include_directories(pointmark_identify PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_identify
  PUBLIC pointmark_extract pointmark_geometry pointmark_base)
