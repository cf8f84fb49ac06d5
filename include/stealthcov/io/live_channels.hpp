#pragma once
// The live channels' wire format (docs/live_protocol.md): their topics, schema names and JSON
// schemas. The live server advertises them and every run's recording.mcap carries them, so they
// sit here, below both.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include <nlohmann/json.hpp>

namespace stealthcov::io {

// The value is the channel id the live server advertises.
enum class LiveChannel : std::uint32_t { State = 1, Scene = 2, Model = 3, Importance = 4 };
inline constexpr std::array<LiveChannel, 4> kLiveChannels{LiveChannel::State, LiveChannel::Scene, LiveChannel::Model,
                                                          LiveChannel::Importance};

const char* topic(LiveChannel channel);        // "/state", …
const char* schema_name(LiveChannel channel);  // "stealthcov.State", …
nlohmann::json schema(LiveChannel channel);    // its JSON Schema (encoding "jsonschema")

// Seconds of mission time between two maps of /importance in a recording (the live stream's 1 Hz),
// and between two of the ROS 2 bridge's /stealthcov/importance.
inline constexpr double kImportancePeriod = 1.0;

// A period of mission time as the nearest whole number of control steps, at least one.
inline long steps_per(double period, double dt) { return std::max(1L, std::lround(period / dt)); }

// The recording's own channel (not advertised live): the model as a foxglove.SceneUpdate
// (schema that of LiveChannel::Scene) that the 3D panels draw.
inline constexpr const char* kModelSceneTopic = "/model/scene";

// The operator's commands as the page publishes them (topic /operator/command): the recording
// keeps the ones the mission applied.
inline constexpr const char* kOperatorCommandTopic = "/operator/command";
inline constexpr const char* kOperatorCommandSchemaName = "stealthcov.OperatorCommand";
nlohmann::json operator_command_schema();

}  // namespace stealthcov::io
