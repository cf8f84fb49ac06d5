#pragma once
// The bridge's Fast DDS participant QoS for a discovery range (discovery.hpp), apart from the
// participant so that tests can check it without joining a domain.
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>

#include "stealthcov/ros2/discovery.hpp"

namespace stealthcov::ros2 {

// Participants of the domain on one host that discovery reaches by unicast: ROS 2 runs one per
// process (each node's, the ros2 daemon's, RViz2's), more than Fast DDS's default 4.
inline constexpr std::uint32_t kInitialPeersPerHost = 32;

// UDPv4 only (no shared memory: a peer of another DDS could not use it).
// - Localhost: discovery by unicast to this host's first kInitialPeersPerHost participants; no
//   multicast. Without static peers every locator is on 127.0.0.1 and nothing else is used; with
//   them the participant listens on every interface (where the peers can reach it).
// - Subnet: Fast DDS's defaults (multicast discovery on 239.255.0.1 at the domain's port, unicast
//   on every interface).
// The static peers are unicast initial peers in either range.
eprosima::fastdds::dds::DomainParticipantQos participant_qos(const Discovery& discovery, int domain_id);

}  // namespace stealthcov::ros2
