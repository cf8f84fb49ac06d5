# The ROS 2 messages of ros2/idl, shared by the bridge's build (fastddsgen, src/ros2) and its
# interop test's (Cyclone DDS's idlc, tests/ros2): package/msg/Name.
set(ros2_idl_dir ${CMAKE_CURRENT_LIST_DIR}/idl)
set(ros2_messages
  builtin_interfaces/msg/Time
  std_msgs/msg/Header
  geometry_msgs/msg/Point
  geometry_msgs/msg/Quaternion
  geometry_msgs/msg/Pose
  geometry_msgs/msg/PoseStamped
  geometry_msgs/msg/Vector3
  geometry_msgs/msg/Twist
  geometry_msgs/msg/Transform
  geometry_msgs/msg/TransformStamped
  geometry_msgs/msg/PoseArray
  tf2_msgs/msg/TFMessage
  rosgraph_msgs/msg/Clock
  builtin_interfaces/msg/Duration
  std_msgs/msg/ColorRGBA
  nav_msgs/msg/MapMetaData
  nav_msgs/msg/OccupancyGrid
  sensor_msgs/msg/Image
  sensor_msgs/msg/RegionOfInterest
  sensor_msgs/msg/CameraInfo
  sensor_msgs/msg/CompressedImage
  visualization_msgs/msg/UVCoordinate
  visualization_msgs/msg/MeshFile
  visualization_msgs/msg/Marker
)
list(TRANSFORM ros2_messages APPEND .idl OUTPUT_VARIABLE ros2_idl_files)
list(TRANSFORM ros2_idl_files PREPEND ${ros2_idl_dir}/)
