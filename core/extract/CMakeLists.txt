# extract: what verification needs before the spectra: registration of a
# suspect (PCA, ICP, affine), and the detection statistics after them.
add_library(pointmark_extract STATIC
  detection.cc
  fpfh.cc
  global_registration.cc
  icp.cc
  registration.cc)
target_include_directories(pointmark_extract PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_extract PUBLIC pointmark_geometry)
