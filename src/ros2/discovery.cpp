#include "stealthcov/ros2/discovery.hpp"

#include <arpa/inet.h>

#include <cstdlib>
#include <memory>
#include <stdexcept>
#include <string_view>

#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include "stealthcov/ros2/participant_qos.hpp"

namespace stealthcov::ros2 {
namespace {

using eprosima::fastrtps::rtps::IPLocator;
using eprosima::fastrtps::rtps::Locator_t;

bool is_ipv4(const std::string& text) {
  in_addr address{};
  return inet_pton(AF_INET, text.c_str(), &address) == 1;
}

// A UDPv4 locator of `address` without a port: Fast DDS gives it the participant's well-known
// ports (an initial peer's, those of the first maxInitialPeersRange participants of the domain).
Locator_t udp_locator(const std::string& address, std::uint32_t port = 0) {
  Locator_t locator;
  IPLocator::setIPv4(locator, address);
  locator.port = port;
  return locator;
}

// RTPS's well-known port of the domain's multicast discovery (PB + DG · domain + d0).
std::uint32_t discovery_multicast_port(int domain_id) { return 7400 + 250 * static_cast<std::uint32_t>(domain_id); }

// ROS_STATIC_PEERS=`all`.
std::vector<std::string> static_peers_from(std::string_view all) {
  std::vector<std::string> peers;
  for (std::string_view text = all; !text.empty();) {
    const std::size_t end = text.find(';');
    std::string peer(text.substr(0, end));
    text.remove_prefix(end == std::string_view::npos ? text.size() : end + 1);
    if (peer.empty()) continue;
    if (!is_ipv4(peer)) {
      throw std::runtime_error("ROS_STATIC_PEERS=" + std::string(all) + ": `" + peer +
                               "` is not an IPv4 address (host names are not resolved)");
    }
    peers.push_back(std::move(peer));
  }
  return peers;
}

}  // namespace

Discovery discovery_from_environment(DiscoveryRange configured) {
  Discovery discovery{.range = configured};
  constexpr const char* kRange = "ROS_AUTOMATIC_DISCOVERY_RANGE";
  const std::string_view range = std::getenv(kRange) != nullptr ? std::getenv(kRange) : "";
  if (range == "LOCALHOST") {
    discovery.range = DiscoveryRange::Localhost;
  } else if (range == "SUBNET") {
    discovery.range = DiscoveryRange::Subnet;
  } else if (range == "OFF") {
    throw std::runtime_error(std::string(kRange) + "=OFF: the ROS 2 bridge would discover nobody (unset it, or set "
                             "LOCALHOST or SUBNET)");
  } else if (!range.empty() && range != "SYSTEM_DEFAULT") {
    throw std::runtime_error(std::string(kRange) + "=" + std::string(range) +
                             ": not one of LOCALHOST, SUBNET, SYSTEM_DEFAULT");
  }
  if (const char* peers = std::getenv("ROS_STATIC_PEERS")) discovery.static_peers = static_peers_from(peers);
  return discovery;
}

eprosima::fastdds::dds::DomainParticipantQos participant_qos(const Discovery& discovery, int domain_id) {
  eprosima::fastdds::dds::DomainParticipantQos qos;
  qos.name("stealthcov");
  qos.transport().use_builtin_transports = false;
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  udp->maxInitialPeersRange = kInitialPeersPerHost;
  auto& builtin = qos.wire_protocol().builtin;
  const Locator_t loopback = udp_locator("127.0.0.1");
  if (discovery.range == DiscoveryRange::Localhost) {
    builtin.initialPeersList.push_back(loopback);
    if (discovery.static_peers.empty()) {
      // With unicast metatraffic locators given, Fast DDS adds no multicast ones.
      udp->interfaceWhiteList.emplace_back("127.0.0.1");
      builtin.metatrafficUnicastLocatorList.push_back(loopback);
      qos.wire_protocol().default_unicast_locator_list.push_back(loopback);
    }
  } else {
    // Fast DDS's default initial peer, which a list of static peers would otherwise replace.
    builtin.initialPeersList.push_back(udp_locator("239.255.0.1", discovery_multicast_port(domain_id)));
  }
  for (const std::string& peer : discovery.static_peers) builtin.initialPeersList.push_back(udp_locator(peer));
  qos.transport().user_transports.push_back(udp);
  return qos;
}

}  // namespace stealthcov::ros2
