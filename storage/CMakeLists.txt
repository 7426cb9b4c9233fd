# storage: the server's escrow (SQLite + blob files), key vault, tokens, claims, audit chain.
find_package(SQLite3 REQUIRED)
file(GLOB POINTMARK_STORAGE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(pointmark_storage STATIC ${POINTMARK_STORAGE_SOURCES})
target_include_directories(pointmark_storage PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(pointmark_storage
  PUBLIC pointmark_core
  PRIVATE SQLite::SQLite3 OpenSSL::Crypto Threads::Threads)
