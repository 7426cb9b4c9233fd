find_package(GTest REQUIRED)
include(GoogleTest)

# One GoogleTest binary per layer; each test file is one concept.
file(GLOB POINTMARK_CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*_test.cc)
add_executable(core_tests ${POINTMARK_CORE_TESTS})
target_link_libraries(core_tests PRIVATE pointmark_core GTest::gtest_main)
target_compile_definitions(core_tests PRIVATE POINTMARK_FIXTURES="${CMAKE_CURRENT_SOURCE_DIR}/fixtures")
gtest_discover_tests(core_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS core)

if(POINTMARK_BUILD_SERVICE)
  file(GLOB POINTMARK_STORAGE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/storage/*_test.cc)
  if(POINTMARK_STORAGE_TESTS)
    add_executable(storage_tests ${POINTMARK_STORAGE_TESTS})
    target_link_libraries(storage_tests PRIVATE pointmark_storage GTest::gtest_main)
    gtest_discover_tests(storage_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS storage)
  endif()
  file(GLOB POINTMARK_SERVER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/*_test.cc)
  if(POINTMARK_SERVER_TESTS)
    add_executable(server_tests ${POINTMARK_SERVER_TESTS})
    target_link_libraries(server_tests PRIVATE pointmark_server_lib GTest::gtest_main)
    target_compile_definitions(server_tests PRIVATE
      POINTMARK_FIXTURES="${CMAKE_CURRENT_SOURCE_DIR}/fixtures"
      POINTMARK_SERVER_BIN="$<TARGET_FILE:pointmark-server>"
      POINTMARK_CLIENT_BIN="$<TARGET_FILE:pointmark>")
    add_dependencies(server_tests pointmark-server pointmark)
    gtest_discover_tests(server_tests DISCOVERY_TIMEOUT 60 PROPERTIES LABELS server)
  endif()
endif()
