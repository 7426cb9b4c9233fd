# attacks: the paper's attacks (and ours) on a marked cloud, for the lab's
# robustness bench and the tests.
add_library(pointmark_attacks STATIC
  attack_internal.cc
  attacks.cc
  combined.cc
  perturb.cc
  resample.cc
  scene.cc
  smoothing.cc
  subset.cc
  transform.cc)
target_include_directories(pointmark_attacks PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_attacks PUBLIC pointmark_geometry)
