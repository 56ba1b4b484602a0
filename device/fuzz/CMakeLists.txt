# libFuzzer targets: the parsers that read bytes from the network and files, built instrumented
# (coverage, AddressSanitizer, UndefinedBehaviorSanitizer) and run for a bounded time by ctest.
set(fuzz_flags -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -g -O1)
add_library(hisc_device_fuzz STATIC ${HISC_DEVICE_SOURCES})
target_compile_options(hisc_device_fuzz PRIVATE ${fuzz_flags})
target_include_directories(hisc_device_fuzz PUBLIC ${CMAKE_SOURCE_DIR}/src)
target_link_libraries(hisc_device_fuzz PUBLIC ${HISC_DEVICE_DEPS})

set(HISC_FUZZ_SECONDS 15 CACHE STRING "How long ctest runs each fuzz target")

# hisc_add_fuzzer(NAME SOURCE): the target, and a ctest that fuzzes it from its kept corpus
# (fuzz/corpus/NAME, read only) into a scratch corpus in the build tree.
function(hisc_add_fuzzer name source)
  add_executable(${name} ${source})
  target_compile_options(${name} PRIVATE ${fuzz_flags})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${name} PRIVATE hisc_device_fuzz)
  target_compile_definitions(${name} PRIVATE HISC_SOURCE_DIR="${CMAKE_SOURCE_DIR}/..")
  set(scratch ${CMAKE_BINARY_DIR}/fuzz-corpus/${name})
  file(MAKE_DIRECTORY ${scratch})
  add_test(NAME ${name}
    COMMAND ${name} -max_total_time=${HISC_FUZZ_SECONDS} -rss_limit_mb=2048 -timeout=10
            -artifact_prefix=${scratch}/ ${scratch} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
endfunction()

hisc_add_fuzzer(fuzz_ouster_packets fuzz_ouster_packets.cpp)
hisc_add_fuzzer(fuzz_ouster_metadata fuzz_ouster_metadata.cpp)
hisc_add_fuzzer(fuzz_pns_datagram fuzz_pns_datagram.cpp)
