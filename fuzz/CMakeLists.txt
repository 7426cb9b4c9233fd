# fuzz: a libFuzzer target for every parser of untrusted bytes (docs/reliability.md).
# Each target's LLVMFuzzerTestOneInput is built one of two ways:
#   NAME_replay  (with the tests): runs the committed corpus fuzz/corpus/NAME,
#                crashes found included, as the CTest test Fuzz.Replay.NAME
#                (label fuzz), in the sanitized build too;
#   NAME_fuzzer  (POINTMARK_FUZZ=ON, clang): the libFuzzer binary of a
#                campaign (fuzz/run.sh).
#   pointmark_fuzz_target(NAME SOURCES ... LIBS ...)
function(pointmark_fuzz_target name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  if(POINTMARK_FUZZ)
    add_executable(${name}_fuzzer ${ARG_SOURCES})
    target_link_libraries(${name}_fuzzer PRIVATE ${ARG_LIBS})
    target_link_options(${name}_fuzzer PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${name}_replay ${ARG_SOURCES} replay_main.cc)
    target_link_libraries(${name}_replay PRIVATE ${ARG_LIBS})
    add_test(NAME Fuzz.Replay.${name}
             COMMAND ${name}_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(Fuzz.Replay.${name} PROPERTIES LABELS fuzz)
  endif()
endfunction()

pointmark_fuzz_target(ply SOURCES ply_fuzzer.cc LIBS pointmark_io)
pointmark_fuzz_target(pcd SOURCES pcd_fuzzer.cc LIBS pointmark_io)
pointmark_fuzz_target(xyz SOURCES xyz_fuzzer.cc LIBS pointmark_io)
pointmark_fuzz_target(record SOURCES record_fuzzer.cc LIBS pointmark_core)
pointmark_fuzz_target(correspondences SOURCES correspondences_fuzzer.cc LIBS pointmark_extract)
if(POINTMARK_BUILD_SERVICE)
  # The authenticator is compiled in rather than linking the server library,
  # so that the fuzz build needs no gRPC.
  pointmark_fuzz_target(bearer SOURCES bearer_fuzzer.cc ${PROJECT_SOURCE_DIR}/server/authenticator.cc
                        LIBS pointmark_storage)
endif()
