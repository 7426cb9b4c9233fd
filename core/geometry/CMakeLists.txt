# geometry: the point cloud, neighbour search, the kNN graph Laplacian, local
# frames and the MLS surface. Depends on base only.
add_library(pointmark_geometry STATIC
  affine_transform.cc
  kd_tree.cc
  knn_graph.cc
  mls.cc
  normals.cc
  pca.cc
  point_cloud.cc
  point_spacing.cc)
target_include_directories(pointmark_geometry PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_geometry PUBLIC pointmark_base Eigen3::Eigen)
