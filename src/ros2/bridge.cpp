#include "stealthcov/ros2/bridge.hpp"

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include "geometry_msgs/msg/PoseArrayPubSubTypes.h"
#include "geometry_msgs/msg/PoseStampedPubSubTypes.h"
#include "geometry_msgs/msg/TwistPubSubTypes.h"
#include "nav_msgs/msg/OccupancyGridPubSubTypes.h"
#include "rosgraph_msgs/msg/ClockPubSubTypes.h"
#include "sensor_msgs/msg/CameraInfoPubSubTypes.h"
#include "sensor_msgs/msg/ImagePubSubTypes.h"
#include "stealthcov/ros2/participant_qos.hpp"
#include "tf2_msgs/msg/TFMessagePubSubTypes.h"
#include "visualization_msgs/msg/MarkerPubSubTypes.h"

namespace stealthcov::ros2 {
namespace dds = eprosima::fastdds::dds;
namespace {

constexpr int kMaxDomainId = 232;  // the highest domain whose ports fit UDP (RTPS port mapping)

// A writer of ROS 2's QoS profiles in plain CDR, as every ROS 2 middleware reads it: reliable
// (the default profile, /tf) or best effort (/clock, sensor data), volatile or transient local
// (latched data), keep last `depth`.
dds::DataWriterQos ros2_writer_qos(const dds::Publisher& publisher, dds::ReliabilityQosPolicyKind reliability,
                                   dds::DurabilityQosPolicyKind durability, std::int32_t depth) {
  dds::DataWriterQos qos = publisher.get_default_datawriter_qos();
  qos.reliability().kind = reliability;
  qos.durability().kind = durability;
  qos.history().kind = dds::KEEP_LAST_HISTORY_QOS;
  qos.history().depth = depth;
  qos.representation().m_value = {dds::XCDR_DATA_REPRESENTATION};
  // The write never waits for a slow reader's acknowledgement: keep-last drops the oldest sample.
  qos.reliability().max_blocking_time = eprosima::fastrtps::Duration_t(0, 0);
  return qos;
}

// The reader's side of the same profile.
dds::DataReaderQos ros2_default_reader_qos(const dds::Subscriber& subscriber) {
  dds::DataReaderQos qos = subscriber.get_default_datareader_qos();
  qos.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
  qos.durability().kind = dds::VOLATILE_DURABILITY_QOS;
  qos.history().kind = dds::KEEP_LAST_HISTORY_QOS;
  qos.history().depth = 10;
  qos.type_consistency().representation.m_value = {dds::XCDR_DATA_REPRESENTATION};
  return qos;
}

// Hands each /cmd_vel sample on as it arrives.
class CmdVelListener final : public dds::DataReaderListener {
 public:
  explicit CmdVelListener(std::function<void(const Vector5&)> on_command) : on_command_(std::move(on_command)) {}
  void on_data_available(dds::DataReader* reader) override {
    Twist twist;
    dds::SampleInfo info;
    while (reader->take_next_sample(&twist, &info) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
      if (info.valid_data) on_command_(operator_command(twist));
    }
  }

 private:
  std::function<void(const Vector5&)> on_command_;
};

}  // namespace

// One topic the bridge writes: its ROS 2 name, type and QoS.
struct WrittenTopic {
  std::string name;  // the ROS 2 name; the DDS topic is rt<name>
  dds::TopicDataType* type;
  dds::ReliabilityQosPolicyKind reliability;
  std::int32_t depth;
  dds::DurabilityQosPolicyKind durability = dds::VOLATILE_DURABILITY_QOS;
};

// ROS 2's sensor-data profile, as camera drivers publish: best effort, keep last 5.
constexpr std::int32_t kSensorDataDepth = 5;

std::string camera_topic(Index drone, const char* leaf) {
  std::string topic = "/";
  topic += drone_frame(drone);
  topic += "/camera/";
  topic += leaf;
  return topic;
}

struct Bridge::Participant {
  dds::DomainParticipant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  // Created in this order, so that a reader that matched the poses has matched /clock before them.
  dds::DataWriter* clock_writer = nullptr;  // where the stamps are mission time
  dds::DataWriter* tf_writer = nullptr;
  dds::DataWriter* drones_writer = nullptr;
  dds::DataWriter* average_writer = nullptr;
  dds::DataWriter* virtual_writer = nullptr;
  dds::DataWriter* importance_writer = nullptr;
  std::vector<dds::DataWriter*> image_writers, camera_info_writers;  // by drone
  dds::DataWriter* model_writer = nullptr;
  std::vector<std::pair<std::string, dds::DataWriter*>> writers;  // by ROS 2 topic name
  std::unique_ptr<CmdVelListener> cmd_vel_listener;  // outlives the reader (deleted in close())
  dds::DataReader* cmd_vel_reader = nullptr;

  explicit Participant(const BridgeOptions& options) {
    const int domain_id = options.domain_id;
    dds::DomainParticipantFactory& factory = *dds::DomainParticipantFactory::get_instance();
    participant = factory.create_participant(domain_id, participant_qos(options.discovery, domain_id));
    if (participant == nullptr) {
      throw std::runtime_error("ros2: Fast DDS could not create a participant in domain " + std::to_string(domain_id));
    }
    publisher = participant->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
    if (publisher == nullptr) {
      close();
      throw std::runtime_error("ros2: Fast DDS could not create the publisher");
    }
    if (options.stamps == StampClock::Mission) {
      clock_writer = writer({"/clock", new rosgraph_msgs::msg::dds_::Clock_PubSubType(),
                             dds::BEST_EFFORT_RELIABILITY_QOS, 1});
    }
    tf_writer = writer({"/tf", new tf2_msgs::msg::dds_::TFMessage_PubSubType(), dds::RELIABLE_RELIABILITY_QOS, 100});
    drones_writer = writer({"/stealthcov/drones", new geometry_msgs::msg::dds_::PoseArray_PubSubType(),
                            dds::RELIABLE_RELIABILITY_QOS, 10});
    average_writer = writer({"/stealthcov/average_pose", new geometry_msgs::msg::dds_::PoseStamped_PubSubType(),
                             dds::RELIABLE_RELIABILITY_QOS, 10});
    virtual_writer = writer({"/stealthcov/virtual_pose", new geometry_msgs::msg::dds_::PoseStamped_PubSubType(),
                             dds::RELIABLE_RELIABILITY_QOS, 10});
    // Depth 1: each map replaces the one before, so a reader that falls behind gets the newest.
    importance_writer = writer({"/stealthcov/importance", new nav_msgs::msg::dds_::OccupancyGrid_PubSubType(),
                                dds::RELIABLE_RELIABILITY_QOS, 1});
    for (Index i = 0; i < options.cameras; ++i) {
      image_writers.push_back(writer({camera_topic(i, "image_raw"), new sensor_msgs::msg::dds_::Image_PubSubType(),
                                      dds::BEST_EFFORT_RELIABILITY_QOS, kSensorDataDepth}));
      camera_info_writers.push_back(writer({camera_topic(i, "camera_info"),
                                            new sensor_msgs::msg::dds_::CameraInfo_PubSubType(),
                                            dds::BEST_EFFORT_RELIABILITY_QOS, kSensorDataDepth}));
    }
    if (options.model) {
      model_writer = writer({"/stealthcov/model", new visualization_msgs::msg::dds_::Marker_PubSubType(),
                             dds::RELIABLE_RELIABILITY_QOS, 1, dds::TRANSIENT_LOCAL_DURABILITY_QOS});
    }
    if (options.on_cmd_vel) subscribe_cmd_vel(options.on_cmd_vel);
  }

  // The writer of `topic` (its type registered once: a second registration of a name is refused
  // and the first kept); throws where Fast DDS cannot make it.
  dds::DataWriter* writer(const WrittenTopic& topic) {
    dds::TypeSupport type(topic.type);
    type.register_type(participant);
    dds::Topic* dds_topic =
        participant->create_topic("rt" + topic.name, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    dds::DataWriter* created =
        dds_topic == nullptr
            ? nullptr
            : publisher->create_datawriter(
                  dds_topic, ros2_writer_qos(*publisher, topic.reliability, topic.durability, topic.depth));
    if (created == nullptr) {
      close();
      throw std::runtime_error("ros2: Fast DDS could not create the writer of " + topic.name);
    }
    writers.emplace_back(topic.name, created);
    return created;
  }

  void subscribe_cmd_vel(const std::function<void(const Vector5&)>& on_command) {
    dds::TypeSupport twist_type(new geometry_msgs::msg::dds_::Twist_PubSubType());
    twist_type.register_type(participant);
    dds::Subscriber* subscriber = participant->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
    dds::Topic* topic = participant->create_topic("rt/cmd_vel", twist_type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    if (subscriber != nullptr && topic != nullptr) {
      cmd_vel_listener = std::make_unique<CmdVelListener>(on_command);
      cmd_vel_reader = subscriber->create_datareader(topic, ros2_default_reader_qos(*subscriber), cmd_vel_listener.get(),
                                                     dds::StatusMask::data_available());
    }
    if (cmd_vel_reader == nullptr) {
      close();
      throw std::runtime_error("ros2: Fast DDS could not subscribe /cmd_vel");
    }
  }
  ~Participant() { close(); }

  void close() {
    if (participant == nullptr) return;
    // The last step reaches the readers matched by now (bounded: a stalled reader cannot hold the
    // program's end).
    if (publisher != nullptr) publisher->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(0, 500'000'000));
    participant->delete_contained_entities();
    dds::DomainParticipantFactory::get_instance()->delete_participant(participant);
    participant = nullptr;
  }
};

int domain_id_from_environment() {
  const char* value = std::getenv("ROS_DOMAIN_ID");
  if (value == nullptr || *value == '\0') return 0;
  const std::string_view text(value);
  int domain_id = -1;
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), domain_id);
  if (error != std::errc() || end != text.data() + text.size() || domain_id < 0 || domain_id > kMaxDomainId) {
    throw std::runtime_error("ROS_DOMAIN_ID=" + std::string(text) + ": not an integer in [0, " +
                             std::to_string(kMaxDomainId) + "]");
  }
  return domain_id;
}

Bridge::Bridge(const BridgeOptions& options)
    : stamps_(options.stamps),
      cameras_enabled_(options.cameras > 0),
      model_enabled_(options.model),
      participant_(std::make_unique<Participant>(options)),
      writer_([this] { write_loop(); }) {}

Bridge::~Bridge() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  handed_over_.notify_one();
  writer_.join();
}

Time Bridge::stamp_for(double mission_time) const {
  return stamps_ == StampClock::Mission ? ros_time(mission_time) : ros_time(std::chrono::system_clock::now());
}

void Bridge::publish(double time, const Vector& state, const core::AveragePose& average,
                     const core::VirtualDrone& virtual_drone) {
  const Time step_stamp = stamp_for(time);
  {
    std::lock_guard lock(mutex_);
    ++counts_.handed;
    if (average.degenerate) ++counts_.no_average;
    if (has_pending_) ++counts_.superseded;
    pending_.stamp = step_stamp;
    pending_.state = state;
    pending_.average = average;
    pending_.virtual_drone = virtual_drone;
    has_pending_ = true;
  }
  handed_over_.notify_one();
}

void Bridge::publish_importance(double time, core::PlanarImportance importance, double z) {
  std::optional<ImportanceMap> replaced = ImportanceMap{.stamp = stamp_for(time), .importance = std::move(importance), .z = z};
  {
    std::lock_guard lock(mutex_);
    std::swap(importance_, replaced);  // the replaced map is freed after the lock is released
  }
  handed_over_.notify_one();
}

void Bridge::publish_images(double time, const std::vector<recon::CapturedView>& views) {
  if (!cameras_enabled_) return;
  // Converted here, so that a view of the wrong size throws to its caller, not in the bridge's thread.
  Capture capture{.stamp = stamp_for(time)};
  for (const recon::CapturedView& view : views) {
    capture.images.push_back({view.drone, camera_info_message(capture.stamp, view.drone, view.intrinsics),
                              image_message(capture.stamp, view.drone, view.intrinsics, view.rgb)});
  }
  Capture dropped;  // freed after the lock is released
  {
    std::lock_guard lock(mutex_);
    if (captures_.size() >= kImageQueueCaptures) {
      dropped = std::move(captures_.front());
      captures_.erase(captures_.begin());
      counts_.images_dropped += static_cast<long>(dropped.images.size());
    }
    captures_.push_back(std::move(capture));
  }
  handed_over_.notify_one();
}

void Bridge::publish_model(double time, const recon::LabelledMesh& mesh) {
  if (!model_enabled_) return;
  // Converted here, so that a bad mesh throws to its caller, not in the bridge's thread.
  std::optional<Marker> replaced = model_marker(stamp_for(time), mesh);  // freed after the lock is released
  {
    std::lock_guard lock(mutex_);
    std::swap(model_, replaced);
  }
  handed_over_.notify_one();
}

bool Bridge::has_work() const { return has_pending_ || importance_ || model_ || !captures_.empty(); }

void Bridge::write_loop() {
  Step step;
  std::unique_lock lock(mutex_);
  while (true) {
    handed_over_.wait(lock, [this] { return has_work() || stopping_; });
    if (!has_work()) return;  // stopping with nothing left to write
    const bool has_step = has_pending_;
    if (has_step) std::swap(step, pending_);
    has_pending_ = false;
    std::optional<ImportanceMap> importance = std::exchange(importance_, std::nullopt);
    std::optional<Marker> model = std::exchange(model_, std::nullopt);
    std::vector<Capture> captures;  // an empty vector allocates nothing
    captures.swap(captures_);
    lock.unlock();
    if (has_step) write(step);
    if (importance) write(*importance);
    for (Capture& capture : captures) write(capture);
    if (model) participant_->model_writer->write(&*model);
    lock.lock();
    if (has_step) ++counts_.published;
    if (importance) ++counts_.maps_published;
    if (model) ++counts_.models_published;
    for (const Capture& capture : captures) counts_.images_published += static_cast<long>(capture.images.size());
  }
}

void Bridge::write(const Step& step) {
  // /clock first, so that a node on simulated time has reached the stamps of what follows.
  if (participant_->clock_writer != nullptr) {
    Clock clock = clock_message(step.stamp);
    participant_->clock_writer->write(&clock);
  }
  const core::Swarm swarm(step.state);
  TFMessage tf = tf_message(step.stamp, swarm, step.average, step.virtual_drone);
  participant_->tf_writer->write(&tf);
  PoseArray drones = drones_message(step.stamp, swarm);
  participant_->drones_writer->write(&drones);
  if (std::optional<PoseStamped> average = pose_message(step.stamp, step.average)) {
    participant_->average_writer->write(&*average);
  }
  PoseStamped virtual_drone = pose_message(step.stamp, step.virtual_drone);
  participant_->virtual_writer->write(&virtual_drone);
}

void Bridge::write(const ImportanceMap& map) {
  largest_importance_ = std::max(largest_importance_, largest_importance(map.importance));
  OccupancyGrid grid = importance_message(map.stamp, map.importance, map.z, largest_importance_);
  participant_->importance_writer->write(&grid);
}

void Bridge::write(Capture& capture) {
  for (CameraImage& image : capture.images) {
    const auto drone = static_cast<std::size_t>(image.drone);
    if (drone >= participant_->image_writers.size()) continue;  // a drone the bridge has no topics for
    // camera_info first: a subscriber that pairs them by stamp has it when the image arrives.
    participant_->camera_info_writers[drone]->write(&image.info);
    participant_->image_writers[drone]->write(&image.image);
  }
}

bool Bridge::wait_for_subscribers(std::string_view topic, int subscribers, std::chrono::milliseconds timeout) const {
  const auto found = std::ranges::find(participant_->writers, topic, [](const auto& entry) { return entry.first; });
  if (found == participant_->writers.end()) return false;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    dds::PublicationMatchedStatus status;
    found->second->get_publication_matched_status(status);
    if (status.current_count >= subscribers) return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

bool Bridge::wait_for_cmd_vel_publishers(int publishers, std::chrono::milliseconds timeout) const {
  if (participant_->cmd_vel_reader == nullptr) return false;
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    dds::SubscriptionMatchedStatus status;
    participant_->cmd_vel_reader->get_subscription_matched_status(status);
    if (status.current_count >= publishers) return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

BridgeCounts Bridge::counts() const {
  std::lock_guard lock(mutex_);
  return counts_;
}

}  // namespace stealthcov::ros2
