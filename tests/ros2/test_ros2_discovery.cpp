// The discovery range: from the configuration and ROS 2's environment variables, and the Fast DDS
// participant QoS built for it (checked as values: no participant joins a domain here).
#include <gtest/gtest.h>

#include <cstdlib>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include "stealthcov/ros2/discovery.hpp"
#include "stealthcov/ros2/participant_qos.hpp"

namespace stealthcov::ros2 {
namespace {

using eprosima::fastrtps::rtps::IPLocator;
using eprosima::fastrtps::rtps::Locator_t;
using eprosima::fastrtps::rtps::LocatorList_t;

// Sets (or, for nullptr, unsets) an environment variable for one test and restores it after.
class ScopedVariable {
 public:
  ScopedVariable(const char* name, const char* value) : name_(name) {
    if (const char* old = std::getenv(name)) old_ = old;
    value != nullptr ? setenv(name, value, 1) : unsetenv(name);
  }
  ~ScopedVariable() { old_ ? setenv(name_, old_->c_str(), 1) : unsetenv(name_); }
  ScopedVariable(const ScopedVariable&) = delete;
  ScopedVariable& operator=(const ScopedVariable&) = delete;

 private:
  const char* name_;
  std::optional<std::string> old_;
};

std::vector<std::string> addresses(const LocatorList_t& locators) {
  std::vector<std::string> list;
  for (const Locator_t& locator : locators) list.push_back(IPLocator::ip_to_string(locator));
  return list;
}

const eprosima::fastdds::rtps::UDPv4TransportDescriptor& only_udp_transport(
    const eprosima::fastdds::dds::DomainParticipantQos& qos) {
  EXPECT_FALSE(qos.transport().use_builtin_transports) << "the built-in transports (shared memory among them) are on";
  EXPECT_EQ(qos.transport().user_transports.size(), 1u);
  using eprosima::fastdds::rtps::UDPv4TransportDescriptor;
  const auto* udp = dynamic_cast<const UDPv4TransportDescriptor*>(qos.transport().user_transports.at(0).get());
  if (udp == nullptr) throw std::logic_error("the transport is not UDPv4");
  return *udp;
}

// The default: this machine only. Every locator the participant listens on or sends discovery to
// is 127.0.0.1, its one interface is loopback, and nothing is multicast.
TEST(Ros2Discovery, DefaultIsThisMachineOnly) {
  const auto qos = participant_qos(Discovery{}, 7);
  const auto& udp = only_udp_transport(qos);
  EXPECT_EQ(udp.interfaceWhiteList, std::vector<std::string>{"127.0.0.1"});
  EXPECT_EQ(udp.maxInitialPeersRange, kInitialPeersPerHost);
  const auto& builtin = qos.wire_protocol().builtin;
  EXPECT_EQ(addresses(builtin.initialPeersList), std::vector<std::string>{"127.0.0.1"});
  EXPECT_EQ(addresses(builtin.metatrafficUnicastLocatorList), std::vector<std::string>{"127.0.0.1"});
  EXPECT_TRUE(builtin.metatrafficMulticastLocatorList.empty());
  EXPECT_EQ(addresses(qos.wire_protocol().default_unicast_locator_list), std::vector<std::string>{"127.0.0.1"});
  EXPECT_TRUE(qos.wire_protocol().default_multicast_locator_list.empty());
  for (const Locator_t& locator : builtin.initialPeersList) {
    EXPECT_EQ(locator.port, 0u) << "an initial peer with a port reaches one participant only";
  }
}

// Subnet: multicast discovery on RTPS's well-known address and the domain's port, every interface.
TEST(Ros2Discovery, SubnetDiscoversByMulticastOnTheDomainsPort) {
  for (int domain : {0, 7, 232}) {
    const auto qos = participant_qos(Discovery{.range = DiscoveryRange::Subnet}, domain);
    EXPECT_TRUE(only_udp_transport(qos).interfaceWhiteList.empty());
    const auto& builtin = qos.wire_protocol().builtin;
    ASSERT_EQ(builtin.initialPeersList.size(), 1u);
    const Locator_t& multicast = *builtin.initialPeersList.begin();
    EXPECT_TRUE(IPLocator::isMulticast(multicast));
    EXPECT_EQ(IPLocator::ip_to_string(multicast), "239.255.0.1");
    EXPECT_EQ(multicast.port, 7400u + 250u * static_cast<unsigned>(domain)) << "domain " << domain;
    EXPECT_TRUE(builtin.metatrafficUnicastLocatorList.empty());
    EXPECT_TRUE(qos.wire_protocol().default_unicast_locator_list.empty());
  }
}

// Static peers are unicast initial peers in either range; with them, localhost listens on every
// interface (a peer elsewhere must reach it) but still sends discovery only to loopback and them.
TEST(Ros2Discovery, StaticPeersAreInitialPeersInEitherRange) {
  const std::vector<std::string> peers = {"192.168.0.12", "10.1.2.3"};
  const auto localhost = participant_qos(Discovery{.range = DiscoveryRange::Localhost, .static_peers = peers}, 3);
  EXPECT_EQ(addresses(localhost.wire_protocol().builtin.initialPeersList),
            (std::vector<std::string>{"127.0.0.1", "192.168.0.12", "10.1.2.3"}));
  EXPECT_TRUE(only_udp_transport(localhost).interfaceWhiteList.empty());
  const auto subnet = participant_qos(Discovery{.range = DiscoveryRange::Subnet, .static_peers = peers}, 3);
  EXPECT_EQ(addresses(subnet.wire_protocol().builtin.initialPeersList),
            (std::vector<std::string>{"239.255.0.1", "192.168.0.12", "10.1.2.3"}));
}

TEST(Ros2Discovery, RangeComesFromTheConfigurationUnlessTheEnvironmentSetsIt) {
  const ScopedVariable no_peers("ROS_STATIC_PEERS", nullptr);
  {
    const ScopedVariable unset("ROS_AUTOMATIC_DISCOVERY_RANGE", nullptr);
    EXPECT_EQ(discovery_from_environment(DiscoveryRange::Localhost).range, DiscoveryRange::Localhost);
    EXPECT_EQ(discovery_from_environment(DiscoveryRange::Subnet).range, DiscoveryRange::Subnet);
    EXPECT_TRUE(discovery_from_environment(DiscoveryRange::Subnet).static_peers.empty());
  }
  for (const char* keeps : {"", "SYSTEM_DEFAULT"}) {
    const ScopedVariable range("ROS_AUTOMATIC_DISCOVERY_RANGE", keeps);
    EXPECT_EQ(discovery_from_environment(DiscoveryRange::Subnet).range, DiscoveryRange::Subnet) << keeps;
  }
  {
    const ScopedVariable range("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET");
    EXPECT_EQ(discovery_from_environment(DiscoveryRange::Localhost).range, DiscoveryRange::Subnet);
  }
  {
    const ScopedVariable range("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST");
    EXPECT_EQ(discovery_from_environment(DiscoveryRange::Subnet).range, DiscoveryRange::Localhost);
  }
}

void expect_refused(const char* variable, const char* value, const std::string& named) {
  const ScopedVariable set(variable, value);
  try {
    discovery_from_environment(DiscoveryRange::Localhost);
    ADD_FAILURE() << "accepted " << variable << "=" << value;
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find(named), std::string::npos) << error.what();
  }
}

TEST(Ros2Discovery, BadEnvironmentIsAnErrorNamingTheVariableAndValue) {
  const ScopedVariable no_peers("ROS_STATIC_PEERS", nullptr);
  expect_refused("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF", "ROS_AUTOMATIC_DISCOVERY_RANGE=OFF");
  expect_refused("ROS_AUTOMATIC_DISCOVERY_RANGE", "localhost", "ROS_AUTOMATIC_DISCOVERY_RANGE=localhost");
  expect_refused("ROS_AUTOMATIC_DISCOVERY_RANGE", "LAN", "ROS_AUTOMATIC_DISCOVERY_RANGE=LAN");
  const ScopedVariable range("ROS_AUTOMATIC_DISCOVERY_RANGE", nullptr);
  expect_refused("ROS_STATIC_PEERS", "192.168.0.1;remote.example", "`remote.example`");
  expect_refused("ROS_STATIC_PEERS", "192.168.0.1;remote.example", "ROS_STATIC_PEERS=192.168.0.1;remote.example");
  expect_refused("ROS_STATIC_PEERS", "10.0.0.256", "`10.0.0.256`");
  expect_refused("ROS_STATIC_PEERS", " 10.0.0.1", "` 10.0.0.1`");
}

TEST(Ros2Discovery, StaticPeersAreTheSemicolonSeparatedAddresses) {
  const ScopedVariable range("ROS_AUTOMATIC_DISCOVERY_RANGE", nullptr);
  const ScopedVariable peers("ROS_STATIC_PEERS", "192.168.0.1;;10.0.0.2;");
  EXPECT_EQ(discovery_from_environment(DiscoveryRange::Localhost).static_peers,
            (std::vector<std::string>{"192.168.0.1", "10.0.0.2"}));
}

}  // namespace
}  // namespace stealthcov::ros2
