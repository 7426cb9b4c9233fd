# io: PLY, PCD (with LZF) and XYZ files, read and written without loss of the
# attributes the method does not touch. Depends on geometry (PointCloud).
# LZF for PCD binary_compressed (Debian package liblzf-dev).
find_package(liblzf REQUIRED)
add_library(pointmark_io STATIC
  cloud_format.cc
  cloud_io.cc
  cloud_io_scalar.cc
  cloud_io_text.cc
  lzf.cc
  pcd_file.cc
  ply_file.cc
  xyz_file.cc)
target_include_directories(pointmark_io PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_io PUBLIC pointmark_geometry PRIVATE liblzf::liblzf)
