#include "cyclone_peer.hpp"

#include <chrono>
#include <thread>

#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>

#include "geometry_msgs/msg/PoseStamped.h"  // idlc's
#include "geometry_msgs/msg/Twist.h"

namespace stealthcov::ros2::test {
namespace {

using CyclonePose = geometry_msgs_msg_dds__PoseStamped_;

std::string loopback_config() {
  return "<CycloneDDS><Domain><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces>"
         "<AllowMulticast>false</AllowMulticast></General>"
         "<Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers>"
         "</Discovery></Domain></CycloneDDS>";
}

PeerPose peer_pose(const CyclonePose& pose) {
  return {.sec = pose.header.stamp.sec,
          .nanosec = pose.header.stamp.nanosec,
          .frame_id = pose.header.frame_id,
          .position = {pose.pose.position.x, pose.pose.position.y, pose.pose.position.z},
          .orientation = {pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z,
                          pose.pose.orientation.w}};
}

}  // namespace

CyclonePeer::CyclonePeer(int domain) {
  domain_ = dds_create_domain(static_cast<dds_domainid_t>(domain), loopback_config().c_str());
  if (domain_ > 0) participant_ = dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
}

int CyclonePeer::pose_topic(const std::string& topic_name) {
  return dds_create_topic(participant_, &geometry_msgs_msg_dds__PoseStamped__desc, topic_name.c_str(), nullptr, nullptr);
}

CyclonePeer::~CyclonePeer() {
  if (participant_ > 0) dds_delete(participant_);
  if (domain_ > 0) dds_delete(domain_);
}

int CyclonePeer::pose_reader(const std::string& topic_name, bool transient_local) {
  const dds_entity_t topic = pose_topic(topic_name);
  if (topic < 0) return topic;
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(qos, transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
  const dds_entity_t reader = dds_create_reader(participant_, topic, qos, nullptr);
  dds_delete_qos(qos);
  return reader;
}

int CyclonePeer::matched_writers(int reader) const {
  dds_subscription_matched_status_t status{};
  dds_get_subscription_matched_status(reader, &status);
  return static_cast<int>(status.current_count);
}

int CyclonePeer::incompatible_qos_count(int reader) const {
  dds_requested_incompatible_qos_status_t status{};
  dds_get_requested_incompatible_qos_status(reader, &status);
  return static_cast<int>(status.total_count);
}

std::vector<PeerPose> CyclonePeer::take(int reader) {
  constexpr int kBatch = 16;
  std::vector<PeerPose> taken;
  void* samples[kBatch] = {};
  dds_sample_info_t infos[kBatch];
  while (true) {
    const dds_return_t count = dds_take(reader, samples, infos, kBatch, kBatch);
    if (count <= 0) break;
    for (int k = 0; k < count; ++k) {
      if (infos[k].valid_data) taken.push_back(peer_pose(*static_cast<const CyclonePose*>(samples[k])));
    }
    dds_return_loan(reader, samples, count);
  }
  return taken;
}

int CyclonePeer::twist_writer(const std::string& topic_name) {
  const dds_entity_t topic =
      dds_create_topic(participant_, &geometry_msgs_msg_dds__Twist__desc, topic_name.c_str(), nullptr, nullptr);
  if (topic < 0) return topic;
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_durability(qos, DDS_DURABILITY_VOLATILE);
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 10);
  const dds_entity_t writer = dds_create_writer(participant_, topic, qos, nullptr);
  dds_delete_qos(qos);
  return writer;
}

int CyclonePeer::matched_readers(int writer) const {
  dds_publication_matched_status_t status{};
  dds_get_publication_matched_status(writer, &status);
  return static_cast<int>(status.current_count);
}

bool CyclonePeer::write_twist(int writer, const std::array<double, 3>& linear, const std::array<double, 3>& angular) {
  geometry_msgs_msg_dds__Twist_ twist{};
  twist.linear = {linear[0], linear[1], linear[2]};
  twist.angular = {angular[0], angular[1], angular[2]};
  return dds_write(writer, &twist) == DDS_RETCODE_OK;
}

std::vector<unsigned char> CyclonePeer::serialized(const PeerPose& pose) {
  // Cyclone's serializer through a writer and a reader of this participant's own (delivered within
  // the process, on a topic nobody else uses).
  const std::string topic_name = "stealthcov_test/serialization";
  const dds_entity_t reader = pose_reader(topic_name);
  const dds_entity_t topic = pose_topic(topic_name);
  if (reader <= 0 || topic <= 0) return {};
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  const dds_entity_t writer = dds_create_writer(participant_, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (writer <= 0) return {};
  std::string frame_id = pose.frame_id;
  CyclonePose sample{};
  sample.header.stamp.sec = pose.sec;
  sample.header.stamp.nanosec = pose.nanosec;
  sample.header.frame_id = frame_id.data();
  sample.pose.position = {pose.position[0], pose.position[1], pose.position[2]};
  sample.pose.orientation = {pose.orientation[0], pose.orientation[1], pose.orientation[2], pose.orientation[3]};
  if (dds_write(writer, &sample) != DDS_RETCODE_OK) return {};
  ddsi_serdata* serdata = nullptr;
  dds_sample_info_t info;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (dds_takecdr(reader, &serdata, 1, &info, 0) != 1) {
    if (std::chrono::steady_clock::now() >= deadline) return {};
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::vector<unsigned char> bytes(ddsi_serdata_size(serdata));
  ddsi_serdata_to_ser(serdata, 0, bytes.size(), bytes.data());
  ddsi_serdata_unref(serdata);
  dds_delete(writer);
  dds_delete(reader);
  return bytes;
}

}  // namespace stealthcov::ros2::test
