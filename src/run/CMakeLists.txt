# Running missions: the mission and its recording, the scenario runner, the experiment and its
# report, rebuilding a summary, and the step benchmark's cases.
add_library(stealthcov_run STATIC
  experiment.cpp
  experiment_cells.cpp
  mcap_recording.cpp
  mission.cpp
  report.cpp
  run_writer.cpp
  scenario_runner.cpp
  step_benchmark.cpp
  summarize.cpp
)
target_include_directories(stealthcov_run PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(stealthcov_run PUBLIC stealthcov_io PRIVATE TBB::tbb)
if(TARGET stealthcov_ros2)
  target_link_libraries(stealthcov_run PRIVATE stealthcov_ros2)
  target_compile_definitions(stealthcov_run PRIVATE STEALTHCOV_WITH_ROS2)
endif()
