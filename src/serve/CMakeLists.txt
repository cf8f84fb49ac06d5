find_package(Boost 1.74 REQUIRED GLOBAL)
find_package(Threads REQUIRED GLOBAL)

add_library(stealthcov_serve STATIC
  client_messages.cpp
  http_access.cpp
  http_path.cpp
  live_mission.cpp
  operator_link.cpp
  protocol.cpp
  replay.cpp
  ros2_control.cpp
  send_queue.cpp
  server.cpp
)
target_include_directories(stealthcov_serve PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(stealthcov_serve PUBLIC stealthcov_run PRIVATE Boost::headers Threads::Threads)
# The page's files in the source tree; `serve --web-root` overrides it.
target_compile_definitions(stealthcov_serve PRIVATE STEALTHCOV_WEB_ROOT="${PROJECT_SOURCE_DIR}/web")
