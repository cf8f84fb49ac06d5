#include "cyclone_peer.hpp"

#include <algorithm>
#include <chrono>
#include <iterator>
#include <thread>
#include <utility>

#include <dds/dds.h>
#include <dds/ddsi/ddsi_serdata.h>

#include "geometry_msgs/msg/PoseArray.h"  // idlc's
#include "geometry_msgs/msg/PoseStamped.h"
#include "geometry_msgs/msg/Twist.h"
#include "nav_msgs/msg/OccupancyGrid.h"
#include "rosgraph_msgs/msg/Clock.h"
#include "sensor_msgs/msg/CameraInfo.h"
#include "sensor_msgs/msg/Image.h"
#include "tf2_msgs/msg/TFMessage.h"
#include "visualization_msgs/msg/Marker.h"

namespace stealthcov::ros2::test {
namespace {

using CyclonePose = geometry_msgs_msg_dds__PoseStamped_;

std::string loopback_config() {
  return "<CycloneDDS><Domain><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces>"
         "<AllowMulticast>false</AllowMulticast></General>"
         "<Discovery><ParticipantIndex>auto</ParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers>"
         "</Discovery></Domain></CycloneDDS>";
}

PeerPose peer_pose(const std_msgs_msg_dds__Header_& header, const geometry_msgs_msg_dds__Pose_& pose) {
  return {.sec = header.stamp.sec,
          .nanosec = header.stamp.nanosec,
          .frame_id = header.frame_id,
          .position = {pose.position.x, pose.position.y, pose.position.z},
          .orientation = {pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w}};
}

PeerPose peer_pose(const CyclonePose& pose) { return peer_pose(pose.header, pose.pose); }

PeerTf peer_tf(const tf2_msgs_msg_dds__TFMessage_& message) {
  PeerTf tf;
  for (std::uint32_t k = 0; k < message.transforms._length; ++k) {
    const geometry_msgs_msg_dds__TransformStamped_& transform = message.transforms._buffer[k];
    const auto& t = transform.transform.translation;
    const auto& q = transform.transform.rotation;
    tf.push_back({.sec = transform.header.stamp.sec,
                  .nanosec = transform.header.stamp.nanosec,
                  .frame_id = transform.header.frame_id,
                  .child_frame_id = transform.child_frame_id,
                  .translation = {t.x, t.y, t.z},
                  .rotation = {q.x, q.y, q.z, q.w}});
  }
  return tf;
}

PeerPoseArray peer_pose_array(const geometry_msgs_msg_dds__PoseArray_& message) {
  PeerPoseArray poses;
  for (std::uint32_t k = 0; k < message.poses._length; ++k) {
    poses.push_back(peer_pose(message.header, message.poses._buffer[k]));
  }
  return poses;
}

long long clock_ns(const rosgraph_msgs_msg_dds__Clock_& message) {
  return message.clock.sec * 1'000'000'000LL + message.clock.nanosec;
}

PeerGrid peer_grid(const nav_msgs_msg_dds__OccupancyGrid_& message) {
  const auto& info = message.info;
  const auto& q = info.origin.orientation;
  return {.sec = message.header.stamp.sec,
          .nanosec = message.header.stamp.nanosec,
          .frame_id = message.header.frame_id,
          .load_sec = info.map_load_time.sec,
          .load_nanosec = info.map_load_time.nanosec,
          .resolution = info.resolution,
          .width = info.width,
          .height = info.height,
          .origin = {info.origin.position.x, info.origin.position.y, info.origin.position.z},
          .orientation = {q.x, q.y, q.z, q.w},
          .data = std::vector<std::int8_t>(message.data._buffer, message.data._buffer + message.data._length)};
}

PeerCameraInfo peer_camera_info(const sensor_msgs_msg_dds__CameraInfo_& message) {
  PeerCameraInfo info{.sec = message.header.stamp.sec,
                      .nanosec = message.header.stamp.nanosec,
                      .frame_id = message.header.frame_id,
                      .width = message.width,
                      .height = message.height,
                      .distortion_model = message.distortion_model,
                      .d = std::vector<double>(message.d._buffer, message.d._buffer + message.d._length)};
  std::copy(std::begin(message.k), std::end(message.k), info.k.begin());
  std::copy(std::begin(message.r), std::end(message.r), info.r.begin());
  std::copy(std::begin(message.p), std::end(message.p), info.p.begin());
  return info;
}

PeerImage peer_image(const sensor_msgs_msg_dds__Image_& message) {
  return {.sec = message.header.stamp.sec,
          .nanosec = message.header.stamp.nanosec,
          .frame_id = message.header.frame_id,
          .width = message.width,
          .height = message.height,
          .step = message.step,
          .encoding = message.encoding,
          .is_bigendian = message.is_bigendian,
          .data = std::vector<std::uint8_t>(message.data._buffer, message.data._buffer + message.data._length)};
}

PeerMarker peer_marker(const visualization_msgs_msg_dds__Marker_& message) {
  PeerMarker marker{.sec = message.header.stamp.sec,
                    .nanosec = message.header.stamp.nanosec,
                    .frame_id = message.header.frame_id,
                    .ns = message.ns,
                    .id = message.id,
                    .type = message.type,
                    .action = message.action,
                    .position = {message.pose.position.x, message.pose.position.y, message.pose.position.z},
                    .scale = {message.scale.x, message.scale.y, message.scale.z},
                    .orientation = {message.pose.orientation.x, message.pose.orientation.y,
                                    message.pose.orientation.z, message.pose.orientation.w},
                    .color = {message.color.r, message.color.g, message.color.b, message.color.a}};
  for (std::uint32_t k = 0; k < message.points._length; ++k) {
    const auto& point = message.points._buffer[k];
    marker.points.push_back({point.x, point.y, point.z});
  }
  for (std::uint32_t k = 0; k < message.colors._length; ++k) {
    const auto& colour = message.colors._buffer[k];
    marker.colors.push_back({colour.r, colour.g, colour.b, colour.a});
  }
  const auto empty = [](const char* text) { return text == nullptr || *text == '\0'; };
  marker.unused_empty = empty(message.texture_resource) && empty(message.texture.format) &&
                        message.texture.data._length == 0 && message.uv_coordinates._length == 0 &&
                        empty(message.text) && empty(message.mesh_resource) && empty(message.mesh_file.filename) &&
                        message.mesh_file.data._length == 0 && !message.mesh_use_embedded_materials &&
                        !message.frame_locked && message.lifetime.sec == 0 && message.lifetime.nanosec == 0;
  return marker;
}

// Takes every sample `reader` holds, each converted by `convert` from the C type Sample.
template <class Sample, class Convert>
auto take_all(int reader, Convert convert) {
  constexpr int kBatch = 16;
  std::vector<decltype(convert(std::declval<const Sample&>()))> taken;
  void* samples[kBatch] = {};
  dds_sample_info_t infos[kBatch];
  while (true) {
    const dds_return_t count = dds_take(reader, samples, infos, kBatch, kBatch);
    if (count <= 0) break;
    for (int k = 0; k < count; ++k) {
      if (infos[k].valid_data) taken.push_back(convert(*static_cast<const Sample*>(samples[k])));
    }
    dds_return_loan(reader, samples, count);
  }
  return taken;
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

int CyclonePeer::reader(int topic, bool transient_local, bool best_effort) {
  if (topic < 0) return topic;
  dds_qos_t* qos = dds_create_qos();
  if (best_effort) {
    dds_qset_reliability(qos, DDS_RELIABILITY_BEST_EFFORT, 0);
  } else {
    dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  }
  dds_qset_durability(qos, transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  dds_qset_history(qos, DDS_HISTORY_KEEP_ALL, 0);
  const dds_entity_t created = dds_create_reader(participant_, topic, qos, nullptr);
  dds_delete_qos(qos);
  return created;
}

int CyclonePeer::pose_reader(const std::string& topic_name, bool transient_local) {
  return reader(pose_topic(topic_name), transient_local, false);
}

int CyclonePeer::tf_reader(const std::string& topic_name) {
  const dds_entity_t topic =
      dds_create_topic(participant_, &tf2_msgs_msg_dds__TFMessage__desc, topic_name.c_str(), nullptr, nullptr);
  return reader(topic, false, false);
}

int CyclonePeer::pose_array_reader(const std::string& topic_name) {
  const dds_entity_t topic =
      dds_create_topic(participant_, &geometry_msgs_msg_dds__PoseArray__desc, topic_name.c_str(), nullptr, nullptr);
  return reader(topic, false, false);
}

int CyclonePeer::clock_reader(const std::string& topic_name, bool best_effort) {
  const dds_entity_t topic =
      dds_create_topic(participant_, &rosgraph_msgs_msg_dds__Clock__desc, topic_name.c_str(), nullptr, nullptr);
  return reader(topic, false, best_effort);
}

int CyclonePeer::topic(const void* descriptor, const std::string& topic_name) {
  return dds_create_topic(participant_, static_cast<const dds_topic_descriptor_t*>(descriptor), topic_name.c_str(),
                          nullptr, nullptr);
}

int CyclonePeer::grid_reader(const std::string& topic_name) {
  return reader(topic(&nav_msgs_msg_dds__OccupancyGrid__desc, topic_name), false, false);
}

std::vector<PeerGrid> CyclonePeer::take_grids(int reader) {
  return take_all<nav_msgs_msg_dds__OccupancyGrid_>(reader, peer_grid);
}

int CyclonePeer::camera_info_reader(const std::string& topic_name) {
  return reader(topic(&sensor_msgs_msg_dds__CameraInfo__desc, topic_name), false, true);
}

std::vector<PeerCameraInfo> CyclonePeer::take_camera_infos(int reader) {
  return take_all<sensor_msgs_msg_dds__CameraInfo_>(reader, peer_camera_info);
}

int CyclonePeer::image_reader(const std::string& topic_name) {
  return reader(topic(&sensor_msgs_msg_dds__Image__desc, topic_name), false, true);
}

std::vector<PeerImage> CyclonePeer::take_images(int reader) {
  return take_all<sensor_msgs_msg_dds__Image_>(reader, peer_image);
}

int CyclonePeer::marker_reader(const std::string& topic_name, bool transient_local) {
  return reader(topic(&visualization_msgs_msg_dds__Marker__desc, topic_name), transient_local, false);
}

std::vector<PeerMarker> CyclonePeer::take_markers(int reader) {
  return take_all<visualization_msgs_msg_dds__Marker_>(reader, peer_marker);
}

std::vector<PeerTf> CyclonePeer::take_tf(int reader) { return take_all<tf2_msgs_msg_dds__TFMessage_>(reader, peer_tf); }

std::vector<PeerPoseArray> CyclonePeer::take_pose_arrays(int reader) {
  return take_all<geometry_msgs_msg_dds__PoseArray_>(reader, peer_pose_array);
}

std::vector<long long> CyclonePeer::take_clock_ns(int reader) {
  return take_all<rosgraph_msgs_msg_dds__Clock_>(reader, clock_ns);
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
  return take_all<CyclonePose>(reader, [](const CyclonePose& pose) { return peer_pose(pose); });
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

std::vector<unsigned char> CyclonePeer::serialized(const char* name, const void* descriptor, const void* sample) {
  // Cyclone's serializer through a writer and a reader of this participant's own (delivered within
  // the process, on a topic of its own that nobody else uses).
  const auto* type = static_cast<const dds_topic_descriptor_t*>(descriptor);
  const std::string topic_name = std::string("stealthcov_test/serialization/") + name;
  const dds_entity_t topic = dds_create_topic(participant_, type, topic_name.c_str(), nullptr, nullptr);
  const dds_entity_t own_reader = reader(topic, false, false);
  if (topic <= 0 || own_reader <= 0) return {};
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  const dds_entity_t writer = dds_create_writer(participant_, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (writer <= 0) return {};
  if (dds_write(writer, sample) != DDS_RETCODE_OK) return {};
  ddsi_serdata* serdata = nullptr;
  dds_sample_info_t info;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (dds_takecdr(own_reader, &serdata, 1, &info, 0) != 1) {
    if (std::chrono::steady_clock::now() >= deadline) return {};
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::vector<unsigned char> bytes(ddsi_serdata_size(serdata));
  ddsi_serdata_to_ser(serdata, 0, bytes.size(), bytes.data());
  ddsi_serdata_unref(serdata);
  dds_delete(writer);
  dds_delete(own_reader);
  return bytes;
}

std::vector<unsigned char> CyclonePeer::serialized(const PeerPose& pose) {
  std::string frame_id = pose.frame_id;
  CyclonePose sample{};
  sample.header.stamp.sec = pose.sec;
  sample.header.stamp.nanosec = pose.nanosec;
  sample.header.frame_id = frame_id.data();
  sample.pose.position = {pose.position[0], pose.position[1], pose.position[2]};
  sample.pose.orientation = {pose.orientation[0], pose.orientation[1], pose.orientation[2], pose.orientation[3]};
  return serialized("pose", &geometry_msgs_msg_dds__PoseStamped__desc, &sample);
}

std::vector<unsigned char> CyclonePeer::serialized(const PeerTf& tf) {
  PeerTf strings = tf;  // the C sample points into these
  std::vector<geometry_msgs_msg_dds__TransformStamped_> transforms(tf.size());
  for (std::size_t k = 0; k < tf.size(); ++k) {
    PeerTransform& from = strings[k];
    geometry_msgs_msg_dds__TransformStamped_& to = transforms[k];
    to.header.stamp.sec = from.sec;
    to.header.stamp.nanosec = from.nanosec;
    to.header.frame_id = from.frame_id.data();
    to.child_frame_id = from.child_frame_id.data();
    to.transform.translation = {from.translation[0], from.translation[1], from.translation[2]};
    to.transform.rotation = {from.rotation[0], from.rotation[1], from.rotation[2], from.rotation[3]};
  }
  tf2_msgs_msg_dds__TFMessage_ sample{};
  sample.transforms._maximum = sample.transforms._length = static_cast<std::uint32_t>(transforms.size());
  sample.transforms._buffer = transforms.data();
  sample.transforms._release = false;
  return serialized("tf", &tf2_msgs_msg_dds__TFMessage__desc, &sample);
}

std::vector<unsigned char> CyclonePeer::serialized(const PeerGrid& grid) {
  std::string frame_id = grid.frame_id;  // the C sample points into these
  std::vector<std::int8_t> data = grid.data;
  nav_msgs_msg_dds__OccupancyGrid_ sample{};
  sample.header.stamp.sec = grid.sec;
  sample.header.stamp.nanosec = grid.nanosec;
  sample.header.frame_id = frame_id.data();
  sample.info.map_load_time.sec = grid.load_sec;
  sample.info.map_load_time.nanosec = grid.load_nanosec;
  sample.info.resolution = grid.resolution;
  sample.info.width = grid.width;
  sample.info.height = grid.height;
  sample.info.origin.position = {grid.origin[0], grid.origin[1], grid.origin[2]};
  sample.info.origin.orientation = {grid.orientation[0], grid.orientation[1], grid.orientation[2], grid.orientation[3]};
  sample.data._maximum = sample.data._length = static_cast<std::uint32_t>(data.size());
  sample.data._buffer = data.data();
  sample.data._release = false;
  return serialized("grid", &nav_msgs_msg_dds__OccupancyGrid__desc, &sample);
}

}  // namespace stealthcov::ros2::test
