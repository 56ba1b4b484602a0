add_library(hisc_sync STATIC live_jump_detector.cpp)
target_include_directories(hisc_sync PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(hisc_sync PUBLIC hisc_lcmtypes Eigen3::Eigen)

add_executable(hisc-jumps hisc_jumps.cpp)
target_link_libraries(hisc-jumps PRIVATE hisc_sync hisc_device CLI11::CLI11 nlohmann_json::nlohmann_json)

add_executable(sync_tests test_live_jump_detector.cpp)
target_link_libraries(sync_tests PRIVATE hisc_sync GTest::gtest_main)
include(GoogleTest)
gtest_discover_tests(sync_tests DISCOVERY_TIMEOUT 30)
