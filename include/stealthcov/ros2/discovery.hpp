#pragma once
// How far the bridge looks for ROS 2 peers, as ROS 2 Jazzy's ROS_AUTOMATIC_DISCOVERY_RANGE and
// ROS_STATIC_PEERS say it: this machine only (the default), or the subnet; and the hosts it
// announces itself to by unicast besides.
#include <string>
#include <vector>

namespace stealthcov::ros2 {

enum class DiscoveryRange { Localhost, Subnet };

struct Discovery {
  DiscoveryRange range = DiscoveryRange::Localhost;
  std::vector<std::string> static_peers;  // IPv4 addresses, in dotted form
};

// The configuration's range (`ros2.discovery`) as the environment amends it:
// ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST or SUBNET replaces it (SYSTEM_DEFAULT, empty or unset
// keep it); ROS_STATIC_PEERS, a `;`-separated list of IPv4 addresses, gives the static peers.
// Throws std::runtime_error naming the variable and its value where it is none of these, and for
// ROS_AUTOMATIC_DISCOVERY_RANGE=OFF (a bridge that discovers nobody).
Discovery discovery_from_environment(DiscoveryRange configured);

}  // namespace stealthcov::ros2
