# pointmark-lab: the research CLI (no server).
find_package(CLI11 QUIET)
file(GLOB POINTMARK_LAB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
if(POINTMARK_LAB_SOURCES)
  add_executable(pointmark-lab ${POINTMARK_LAB_SOURCES})
  target_link_libraries(pointmark-lab PRIVATE pointmark_core)
endif()
