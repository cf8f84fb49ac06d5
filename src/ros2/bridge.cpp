#include "stealthcov/ros2/bridge.hpp"

#include <charconv>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <string_view>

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
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include "geometry_msgs/msg/PoseStampedPubSubTypes.h"
#include "geometry_msgs/msg/TwistPubSubTypes.h"

namespace stealthcov::ros2 {
namespace dds = eprosima::fastdds::dds;
namespace {

constexpr int kMaxDomainId = 232;  // the highest domain whose ports fit UDP (RTPS port mapping)
// Participants of the domain on this host that discovery reaches by unicast: ROS 2 runs one per
// process (each node's, the ros2 daemon's, RViz2's), more than Fast DDS's default 4.
constexpr std::uint32_t kInitialPeers = 32;

dds::DomainParticipantQos loopback_participant_qos() {
  dds::DomainParticipantQos qos;
  qos.name("stealthcov");
  // UDPv4 on loopback only: no shared memory (a peer of another DDS could not use it), no
  // multicast; with unicast metatraffic locators given, Fast DDS adds no multicast ones. A locator
  // without a port gets this participant's well-known ports, an initial peer without one those of
  // the first kInitialPeers participants of the domain on this host.
  qos.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  udp->interfaceWhiteList.emplace_back("127.0.0.1");
  udp->maxInitialPeersRange = kInitialPeers;
  qos.transport().user_transports.push_back(udp);
  eprosima::fastrtps::rtps::Locator_t loopback;
  eprosima::fastrtps::rtps::IPLocator::setIPv4(loopback, 127, 0, 0, 1);
  qos.wire_protocol().builtin.metatrafficUnicastLocatorList.push_back(loopback);
  qos.wire_protocol().builtin.initialPeersList.push_back(loopback);
  qos.wire_protocol().default_unicast_locator_list.push_back(loopback);
  return qos;
}

// ROS 2's default QoS (rmw_qos_profile_default) in plain CDR, as every ROS 2 middleware reads it.
dds::DataWriterQos ros2_default_writer_qos(const dds::Publisher& publisher) {
  dds::DataWriterQos qos = publisher.get_default_datawriter_qos();
  qos.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
  qos.durability().kind = dds::VOLATILE_DURABILITY_QOS;
  qos.history().kind = dds::KEEP_LAST_HISTORY_QOS;
  qos.history().depth = 10;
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

struct Bridge::Participant {
  dds::DomainParticipant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  dds::Topic* average_topic = nullptr;
  dds::Topic* virtual_topic = nullptr;
  dds::DataWriter* average_writer = nullptr;
  dds::DataWriter* virtual_writer = nullptr;
  std::unique_ptr<CmdVelListener> cmd_vel_listener;  // outlives the reader (deleted in close())
  dds::DataReader* cmd_vel_reader = nullptr;

  explicit Participant(const BridgeOptions& options) {
    const int domain_id = options.domain_id;
    dds::DomainParticipantFactory& factory = *dds::DomainParticipantFactory::get_instance();
    participant = factory.create_participant(domain_id, loopback_participant_qos());
    if (participant == nullptr) {
      throw std::runtime_error("ros2: Fast DDS could not create a participant in domain " + std::to_string(domain_id));
    }
    dds::TypeSupport pose_type(new geometry_msgs::msg::dds_::PoseStamped_PubSubType());
    pose_type.register_type(participant);
    publisher = participant->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
    average_topic = participant->create_topic("rt/stealthcov/average_pose", pose_type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    virtual_topic = participant->create_topic("rt/stealthcov/virtual_pose", pose_type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    if (publisher == nullptr || average_topic == nullptr || virtual_topic == nullptr) {
      close();
      throw std::runtime_error("ros2: Fast DDS could not create the publisher or the pose topics");
    }
    const dds::DataWriterQos writer_qos = ros2_default_writer_qos(*publisher);
    average_writer = publisher->create_datawriter(average_topic, writer_qos);
    virtual_writer = publisher->create_datawriter(virtual_topic, writer_qos);
    if (average_writer == nullptr || virtual_writer == nullptr) {
      close();
      throw std::runtime_error("ros2: Fast DDS could not create the pose writers");
    }
    if (options.on_cmd_vel) subscribe_cmd_vel(options.on_cmd_vel);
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
    // The last poses reach the readers matched by now (bounded: a stalled reader cannot hold the
    // program's end).
    for (dds::DataWriter* writer : {average_writer, virtual_writer}) {
      if (writer != nullptr) writer->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(0, 500'000'000));
    }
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
    : participant_(std::make_unique<Participant>(options)), writer_([this] { write_loop(); }) {}

Bridge::~Bridge() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  handed_over_.notify_one();
  writer_.join();
}

void Bridge::publish(double time, const core::AveragePose& average, const core::VirtualDrone& virtual_drone) {
  Poses poses{.average = pose_message(time, average), .virtual_drone = pose_message(time, virtual_drone)};
  {
    std::lock_guard lock(mutex_);
    ++counts_.handed;
    if (!poses.average) ++counts_.no_average;
    if (pending_) ++counts_.superseded;
    pending_ = std::move(poses);
  }
  handed_over_.notify_one();
}

void Bridge::write_loop() {
  std::unique_lock lock(mutex_);
  while (true) {
    handed_over_.wait(lock, [this] { return pending_ || stopping_; });
    if (!pending_) return;  // stopping with nothing left to write
    Poses poses = std::move(*pending_);
    pending_.reset();
    lock.unlock();
    if (poses.average) participant_->average_writer->write(&*poses.average);
    participant_->virtual_writer->write(&poses.virtual_drone);
    lock.lock();
    ++counts_.published;
  }
}

bool Bridge::wait_for_subscribers(int subscribers, std::chrono::milliseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    dds::PublicationMatchedStatus average, virtual_drone;
    participant_->average_writer->get_publication_matched_status(average);
    participant_->virtual_writer->get_publication_matched_status(virtual_drone);
    if (average.current_count >= subscribers && virtual_drone.current_count >= subscribers) return true;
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
