// The two measurements of the ROS 2 bridge, run by hand (not a test: the figures depend on the
// machine): `stealthcov serve --speed 1 --ros2` as a child with a Cyclone DDS node subscribed to
// every topic the bridge writes, which
//   - sends /cmd_vel at 20 Hz, as a teleoperation node does, from a standing swarm, and times the
//     wall time from the first command to the first average pose that moved (then stops, lets
//     the deadman stop the swarm and starts again, alternating forward and back);
//   - reads the achieved speed the live status reports (state.jsonl's `speed`, mission seconds per
//     wall second over the last second) over the whole mission.
// Usage: ros2_measure [--duration S] [--samples N] [--config FILE] [--out DIR]; prints JSON.
#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <numeric>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "cyclone_peer.hpp"

namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using stealthcov::ros2::test::CyclonePeer;
using stealthcov::ros2::test::PeerPose;
using stealthcov::ros2::test::wait_until;

constexpr int kDrones = 3;  // configs/live_small.yaml's

struct Options {
  double duration = 100.0;  // s of mission, at speed 1 as much wall time
  int samples = 40;
  std::filesystem::path config = std::filesystem::path(STEALTHCOV_SOURCE_DIR) / "configs/live_small.yaml";
  std::filesystem::path out_dir = std::filesystem::temp_directory_path() / ("stealthcov_ros2_measure_" + std::to_string(getpid()));
};

Options parse(int argc, char** argv) {
  Options options;
  for (int k = 1; k + 1 < argc; k += 2) {
    const std::string key = argv[k], value = argv[k + 1];
    if (key == "--duration") {
      options.duration = std::stod(value);
    } else if (key == "--samples") {
      options.samples = std::stoi(value);
    } else if (key == "--config") {
      options.config = value;
    } else if (key == "--out") {
      options.out_dir = value;
    } else {
      throw std::invalid_argument("ros2_measure: unknown option " + key);
    }
  }
  return options;
}

double percentile(std::vector<double> values, double fraction) {
  if (values.empty()) return std::nan("");
  std::sort(values.begin(), values.end());
  const double position = fraction * static_cast<double>(values.size() - 1);
  const auto below = static_cast<std::size_t>(std::floor(position));
  const std::size_t above = std::min(below + 1, values.size() - 1);
  return values[below] + (position - static_cast<double>(below)) * (values[above] - values[below]);
}

// Every reader of the bridge's topics, drained into counts; the newest average pose kept.
struct Subscriber {
  explicit Subscriber(CyclonePeer& cyclone) : cyclone(cyclone) {
    average = cyclone.pose_reader("rt/stealthcov/average_pose");
    virtual_pose = cyclone.pose_reader("rt/stealthcov/virtual_pose");
    tf = cyclone.tf_reader("rt/tf");
    drones = cyclone.pose_array_reader("rt/stealthcov/drones");
    importance = cyclone.grid_reader("rt/stealthcov/importance");
    model = cyclone.marker_reader("rt/stealthcov/model", true);
    for (int i = 0; i < kDrones; ++i) {
      const std::string prefix = "rt/drone" + std::to_string(i) + "/camera/";
      images.push_back(cyclone.image_reader(prefix + "image_raw"));
      infos.push_back(cyclone.camera_info_reader(prefix + "camera_info"));
    }
  }

  std::vector<int> readers() const {
    std::vector<int> all{average, virtual_pose, tf, drones, importance, model};
    all.insert(all.end(), images.begin(), images.end());
    all.insert(all.end(), infos.begin(), infos.end());
    return all;
  }

  void drain() {
    for (PeerPose& pose : cyclone.take(average)) {
      ++counts["/stealthcov/average_pose"];
      if (!newest || pose.stamp_ns() > newest->stamp_ns()) newest = pose;
    }
    counts["/stealthcov/virtual_pose"] += static_cast<long>(cyclone.take(virtual_pose).size());
    counts["/tf"] += static_cast<long>(cyclone.take_tf(tf).size());
    counts["/stealthcov/drones"] += static_cast<long>(cyclone.take_pose_arrays(drones).size());
    counts["/stealthcov/importance"] += static_cast<long>(cyclone.take_grids(importance).size());
    counts["/stealthcov/model"] += static_cast<long>(cyclone.take_markers(model).size());
    for (int i = 0; i < kDrones; ++i) {
      const std::string prefix = "/drone" + std::to_string(i) + "/camera/";
      counts[prefix + "image_raw"] += static_cast<long>(cyclone.take_images(images[i]).size());
      counts[prefix + "camera_info"] += static_cast<long>(cyclone.take_camera_infos(infos[i]).size());
    }
  }

  CyclonePeer& cyclone;
  int average = 0, virtual_pose = 0, tf = 0, drones = 0, importance = 0, model = 0;
  std::vector<int> images, infos;
  std::map<std::string, long> counts;
  std::optional<PeerPose> newest;
};

pid_t spawn_serve(const Options& options, const std::filesystem::path& log) {
  const std::vector<std::string> arguments{STEALTHCOV_BINARY,
                                           "serve",
                                           options.config.string(),
                                           "--ros2",
                                           "--speed",
                                           "1",
                                           "--listen",
                                           "127.0.0.1:0",
                                           "--out",
                                           options.out_dir.string(),
                                           "--set",
                                           "scenario.duration=" + std::to_string(options.duration)};
  std::vector<char*> argv;
  for (const std::string& argument : arguments) argv.push_back(const_cast<char*>(argument.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  pid_t pid = -1;
  const int error = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (error != 0) throw std::runtime_error("ros2_measure: could not start " + arguments[0]);
  return pid;
}

}  // namespace

int main(int argc, char** argv) {
  const Options options = parse(argc, argv);
  std::filesystem::remove_all(options.out_dir);
  std::filesystem::create_directories(options.out_dir.parent_path());
  const int domain = stealthcov::ros2::test::test_domain();
  setenv("ROS_DOMAIN_ID", std::to_string(domain).c_str(), 1);
  CyclonePeer cyclone(domain);
  if (!cyclone.ok()) {
    std::cerr << "ros2_measure: Cyclone DDS could not join domain " << domain << "\n";
    return 1;
  }
  Subscriber subscriber(cyclone);
  const int cmd_vel = cyclone.twist_writer("rt/cmd_vel");
  const std::filesystem::path log = options.out_dir.string() + ".log";
  const pid_t child = spawn_serve(options, log);
  const auto started = Clock::now();

  const auto stop_child = [&] {
    kill(child, SIGTERM);
    int status = 0;
    waitpid(child, &status, 0);
  };
  const bool matched = wait_until(
      [&] {
        for (int reader : subscriber.readers()) {
          if (cyclone.matched_writers(reader) < 1) return false;
        }
        return cyclone.matched_readers(cmd_vel) >= 1;
      },
      60s);
  if (!matched) {
    stop_child();
    std::cerr << "ros2_measure: not every topic matched in 60 s (see " << log << ")\n";
    return 1;
  }
  wait_until([&] { subscriber.drain(); return subscriber.newest.has_value(); }, 10s);

  // /cmd_vel → moved average pose, from a standing swarm each time.
  std::vector<double> latency_ms;
  int lost = 0;
  auto last_command = Clock::now() - 10s;
  const auto pump_for = [&](std::chrono::milliseconds span) {
    const auto until = Clock::now() + span;
    while (Clock::now() < until) {
      subscriber.drain();
      std::this_thread::sleep_for(1ms);
    }
  };
  pump_for(2000ms);
  for (int sample = 0; sample < options.samples; ++sample) {
    // The deadman (0.3 s) has stopped the swarm, and a few steps have shown it standing.
    pump_for(std::chrono::duration_cast<std::chrono::milliseconds>(last_command + 700ms - Clock::now()));
    const double standing_x = subscriber.newest->position[0];
    const double vx = sample % 2 == 0 ? 0.2 : -0.2;
    const auto first = Clock::now();
    std::optional<double> moved_ms;
    for (int command = 0; !moved_ms && command < 40; ++command) {
      cyclone.write_twist(cmd_vel, {vx, 0.0, 0.0}, {0.0, 0.0, 0.0});
      last_command = Clock::now();
      const auto next = first + (command + 1) * 50ms;
      while (!moved_ms && Clock::now() < next) {
        subscriber.drain();
        if (std::abs(subscriber.newest->position[0] - standing_x) > 1e-9) {
          moved_ms = std::chrono::duration<double, std::milli>(Clock::now() - first).count();
        }
        std::this_thread::sleep_for(200us);
      }
    }
    if (moved_ms) {
      latency_ms.push_back(*moved_ms);
    } else {
      ++lost;
    }
  }

  // The rest of the mission, subscribed, then the finished recording.
  const auto mission_end = started + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options.duration));
  while (Clock::now() < mission_end + 5s) pump_for(100ms);
  stop_child();
  subscriber.drain();

  std::vector<double> speeds;
  double last_time = 0.0;
  std::ifstream states(options.out_dir / "state.jsonl");
  for (std::string line; std::getline(states, line);) {
    const nlohmann::json state = nlohmann::json::parse(line);
    last_time = state.at("t").get<double>();
    // The first second's window holds the start.
    if (last_time >= 2.0 && !state.at("finished").get<bool>()) speeds.push_back(state.at("speed").get<double>());
  }
  const nlohmann::json summary = nlohmann::json::parse(std::ifstream(options.out_dir / "summary.json"));
  const long below = std::count_if(speeds.begin(), speeds.end(), [](double speed) { return speed < 0.99; });
  nlohmann::json report{
      {"mission_s", last_time},
      {"cmd_vel_to_moved_pose_ms",
       {{"samples", latency_ms.size()},
        {"no_move", lost},
        {"median", percentile(latency_ms, 0.5)},
        {"p90", percentile(latency_ms, 0.9)},
        {"min", percentile(latency_ms, 0.0)},
        {"max", percentile(latency_ms, 1.0)}}},
      {"achieved_speed",
       {{"states", speeds.size()},
        {"min", percentile(speeds, 0.0)},
        {"p10", percentile(speeds, 0.1)},
        {"median", percentile(speeds, 0.5)},
        {"mean", speeds.empty() ? 0.0 : std::accumulate(speeds.begin(), speeds.end(), 0.0) / speeds.size()},
        {"below_0_99", below}}},
      {"received", subscriber.counts},
      {"ros2_images_dropped", summary.value("ros2_images_dropped", -1L)},
      {"cmd_vel_refused", summary.value("cmd_vel_refused", -1L)}};
  std::cout << report.dump(2) << "\n";
  return 0;
}
