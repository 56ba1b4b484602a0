add_executable(hisc-lcm-vectors lcm_vectors.cpp)
target_link_libraries(hisc-lcm-vectors PRIVATE hisc_lcmtypes nlohmann_json::nlohmann_json)

add_executable(device_tests
  test_ip_reassembly.cpp
  test_npy_writer.cpp
)
target_link_libraries(device_tests PRIVATE hisc_device GTest::gtest_main)
target_compile_definitions(device_tests PRIVATE
  HISC_SOURCE_DIR="${CMAKE_SOURCE_DIR}/.."
)
include(GoogleTest)
gtest_discover_tests(device_tests DISCOVERY_TIMEOUT 30)
