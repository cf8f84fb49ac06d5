# The bridge's conversions, without DDS.
stealthcov_add_test(test_ros2_messages SOURCES test_ros2_messages.cpp LIBS stealthcov_ros2)
