add_executable(hisc-lcm-vectors lcm_vectors.cpp)
target_link_libraries(hisc-lcm-vectors PRIVATE hisc_lcmtypes nlohmann_json::nlohmann_json)

add_executable(device_tests
  test_dump_tool.cpp
  test_ip_reassembly.cpp
  test_npy_writer.cpp
  test_ouster_frames.cpp
  test_ouster_inputs.cpp
  test_ouster_metadata.cpp
  test_ouster_packets.cpp
  test_ouster_reference.cpp
  test_pns_datagram.cpp
)
target_link_libraries(device_tests PRIVATE hisc_device GTest::gtest_main)
target_compile_definitions(device_tests PRIVATE
  HISC_SOURCE_DIR="${CMAKE_SOURCE_DIR}/.."
  HISC_OUSTER_DUMP="$<TARGET_FILE:hisc-ouster-dump>"
)
add_dependencies(device_tests hisc-ouster-dump)
include(GoogleTest)
gtest_discover_tests(device_tests DISCOVERY_TIMEOUT 30)
