#pragma once
// The ROS 2 bridge: a Fast DDS participant that follows ROS 2's conventions (topic `/a/b` is DDS
// topic `rt/a/b`, XCDR1, ROS 2's default QoS), so that `ros2 topic echo`, RViz2 and any ROS 2 node
// in the same domain see the swarm. It publishes (frames and conversions in messages.hpp):
//   /tf                       tf2_msgs/TFMessage        reliable, volatile, keep last 100
//   /stealthcov/drones        geometry_msgs/PoseArray   reliable, volatile, keep last 10
//   /stealthcov/average_pose  geometry_msgs/PoseStamped reliable, volatile, keep last 10
//   /stealthcov/virtual_pose  geometry_msgs/PoseStamped reliable, volatile, keep last 10
//   /clock                    rosgraph_msgs/Clock       best effort, volatile, keep last 1
//                             (only where the stamps are mission time)
//   /stealthcov/importance    nav_msgs/OccupancyGrid    reliable, volatile, keep last 1
//   with cameras (the run's reconstruction), per drone i:
//   /drone<i>/camera/image_raw    sensor_msgs/Image      best effort, volatile, keep last 5
//   /drone<i>/camera/camera_info  sensor_msgs/CameraInfo best effort, volatile, keep last 5
//   with a model:
//   /stealthcov/model         visualization_msgs/Marker reliable, transient local, keep last 1
// The caller hands each step, φ map and model over through a latest-wins slot, and each capture's
// images through a bounded queue that drops the oldest capture (counted); a thread of the
// bridge's own writes them out, so a slow or stalled peer never holds up the mission. Where
// asked, it subscribes `/cmd_vel` (geometry_msgs/Twist, reliable, volatile, keep last 10) and
// hands each command on.
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string_view>
#include <thread>
#include <vector>

#include "stealthcov/ros2/discovery.hpp"
#include "stealthcov/ros2/messages.hpp"

namespace stealthcov::ros2 {

// What the messages' stamps are, as ROS 2's use_sim_time sees them: mission time (from 0),
// published on /clock, where time is simulated (`run`, `serve --speed` ≠ 1); else the system
// clock when the step is handed over, and no /clock.
enum class StampClock { Mission, System };

struct BridgeOptions {
  int domain_id = 0;  // the DDS domain, ROS_DOMAIN_ID
  StampClock stamps = StampClock::Mission;
  // By default this machine only (UDPv4 on 127.0.0.1, no multicast, the initial peers on
  // loopback), as ROS 2 Jazzy's ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST or Humble's
  // ROS_LOCALHOST_ONLY=1 does (participant_qos.hpp).
  Discovery discovery;
  // Where set, `/cmd_vel` is subscribed and each message's operator_command handed to this, on a
  // thread of Fast DDS's.
  std::function<void(const Vector5& command)> on_cmd_vel;
  // Drones 0 … cameras − 1 get /drone<i>/camera/image_raw and camera_info (0: none).
  int cameras = 0;
  bool model = false;  // /stealthcov/model
};

// How many captures may wait for the bridge's thread before the oldest is dropped.
inline constexpr std::size_t kImageQueueCaptures = 2;

// ROS_DOMAIN_ID from the environment (0 where unset); throws std::runtime_error naming the
// variable and its value where it is not an integer in [0, 232].
int domain_id_from_environment();

// Counts of the hand-off, for the run's summary and for tests.
struct BridgeCounts {
  long handed = 0;      // steps handed over
  long published = 0;   // steps written to DDS
  long superseded = 0;  // steps replaced by a newer one before the bridge's thread took them
  long no_average = 0;  // steps whose average had no axis (no average pose, no map → average)
  long maps_published = 0;    // φ maps written to /stealthcov/importance
  long models_published = 0;  // models written to /stealthcov/model
  long images_published = 0;  // camera images written (each with its camera info)
  long images_dropped = 0;    // camera images dropped, the queue full, before the bridge's thread took them
};

class Bridge {
 public:
  explicit Bridge(const BridgeOptions& options);
  ~Bridge();  // writes what was handed over last, then leaves the domain
  Bridge(const Bridge&) = delete;
  Bridge& operator=(const Bridge&) = delete;

  // The step at mission time `time` (the drones' state G, 5n, drone-major as core::Swarm's), to
  // publish; never blocks on DDS and, once the first two steps have sized both slots, allocates
  // nothing.
  void publish(double time, const Vector& state, const core::AveragePose& average,
               const core::VirtualDrone& virtual_drone);
  // φ on x–y at mission time `time`, the grid's floor at height z (the caller keeps the live
  // channel's rate): latest wins. Values are scaled against the largest φ published so far.
  void publish_importance(double time, core::PlanarImportance importance, double z);
  // One capture's rendered views at mission time `time` (ignored without cameras); where
  // kImageQueueCaptures captures wait already, the oldest is dropped and its images counted.
  // Throws std::invalid_argument where a view's rgb does not fit its intrinsics.
  void publish_images(double time, const std::vector<recon::CapturedView>& views);
  // The live model at mission time `time` (ignored without `model`): latest wins. Throws
  // std::invalid_argument where a triangle names a missing vertex.
  void publish_model(double time, const recon::LabelledMesh& mesh);

  // Waits up to `timeout` until the writer of the ROS 2 topic `topic` (e.g. "/tf") has at least
  // `subscribers` matched readers (false for a topic the bridge does not write).
  bool wait_for_subscribers(std::string_view topic, int subscribers, std::chrono::milliseconds timeout) const;
  // Waits up to `timeout` until `/cmd_vel` has at least `publishers` matched writers (false
  // without the subscription).
  bool wait_for_cmd_vel_publishers(int publishers, std::chrono::milliseconds timeout) const;

  BridgeCounts counts() const;

 private:
  struct Participant;  // the Fast DDS entities
  struct Step {
    Time stamp;
    Vector state;
    core::AveragePose average;
    core::VirtualDrone virtual_drone;
  };
  struct ImportanceMap {
    Time stamp;
    core::PlanarImportance importance;
    double z = 0.0;
  };
  struct CameraImage {
    int drone = 0;
    CameraInfo info;
    Image image;
  };
  struct Capture {
    Time stamp;
    std::vector<CameraImage> images;
  };

  Time stamp_for(double mission_time) const;  // as `stamps` says
  bool has_work() const;  // under mutex_
  void write_loop();
  void write(const Step& step);
  void write(const ImportanceMap& map);
  void write(Capture& capture);

  StampClock stamps_;
  bool cameras_enabled_ = false, model_enabled_ = false;
  std::unique_ptr<Participant> participant_;
  mutable std::mutex mutex_;
  std::condition_variable handed_over_;
  Step pending_;  // latest wins; the writer's thread swaps it with its own, so neither reallocates
  bool has_pending_ = false;
  std::optional<ImportanceMap> importance_;
  std::optional<Marker> model_;
  std::vector<Capture> captures_;  // oldest first, at most kImageQueueCaptures
  float largest_importance_ = 0.0f;  // of every map written, as the live page scales φ
  bool stopping_ = false;
  BridgeCounts counts_;
  std::thread writer_;
};

}  // namespace stealthcov::ros2
