add_library(hisc_replay STATIC
  bvh_reader.cpp
  bvh_source.cpp
  log_source.cpp
  pacer.cpp
  pcap_source.cpp
  timeline.cpp
  udp_sender.cpp
)
target_include_directories(hisc_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(hisc_replay PUBLIC hisc_device)

add_executable(hisc-replay hisc_replay.cpp)
target_link_libraries(hisc-replay PRIVATE hisc_replay CLI11::CLI11)

add_executable(replay_tests tests/test_bvh_reader.cpp tests/test_replay_sources.cpp tests/test_replay_send.cpp)
target_link_libraries(replay_tests PRIVATE hisc_replay GTest::gtest_main)
target_compile_definitions(replay_tests PRIVATE HISC_SOURCE_DIR="${CMAKE_SOURCE_DIR}/..")
include(GoogleTest)
gtest_discover_tests(replay_tests DISCOVERY_TIMEOUT 30)
