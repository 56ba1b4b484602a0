# The capture daemon (issue 5): library, tool and unit tests. docs/capture.md.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_path(HTTPLIB_INCLUDE_DIR httplib.h REQUIRED)
find_package(Threads REQUIRED)

add_library(hisc_capture STATIC
  atomic_file.cpp
  button.cpp
  clock.cpp
  control_socket.cpp
  daemon.cpp
  event_log_file.cpp
  event_stream.cpp
  gap_counter.cpp
  http_api.cpp
  live_map.cpp
  live_status.cpp
  log_session.cpp
  log_writer.cpp
  manifest.cpp
  messages.cpp
  mocap_attribution.cpp
  odometry_thread.cpp
  ouster_http.cpp
  publisher.cpp
  receiver.cpp
  rig_config.cpp
  sensor_metadata.cpp
  status.cpp
  stream_health.cpp
  streams.cpp
  udp_receiver.cpp
)
target_include_directories(hisc_capture PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/.. ${HTTPLIB_INCLUDE_DIR})
target_link_libraries(hisc_capture PUBLIC hisc_device hisc_odometry hisc_sync PkgConfig::HTTPLIB CLI11::CLI11 Threads::Threads)
target_compile_definitions(hisc_capture PRIVATE HISC_SOURCE_WEB_DIR="${CMAKE_SOURCE_DIR}/web")

add_executable(hisc-capture hisc_capture.cpp)
target_link_libraries(hisc-capture PRIVATE hisc_capture)

add_executable(capture_tests
  tests/test_clock.cpp
  tests/test_control.cpp
  tests/test_event_log.cpp
  tests/test_gaps.cpp
  tests/test_input_event.cpp
  tests/test_live.cpp
  tests/test_messages.cpp
  tests/test_rig_config.cpp
  tests/test_session.cpp
)
target_link_libraries(capture_tests PRIVATE hisc_capture GTest::gtest_main)
target_compile_definitions(capture_tests PRIVATE
  HISC_SOURCE_DIR="${CMAKE_SOURCE_DIR}/.."
  HISC_PYTHON="${CMAKE_SOURCE_DIR}/../.venv/bin/python"
  HISC_CAPTURE="$<TARGET_FILE:hisc-capture>")
add_dependencies(capture_tests hisc-capture)
include(GoogleTest)
gtest_discover_tests(capture_tests DISCOVERY_TIMEOUT 30)
