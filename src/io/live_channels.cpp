#include "stealthcov/io/live_channels.hpp"

#include <string>

namespace stealthcov::io {
namespace {

using nlohmann::json;

json number() { return {{"type", "number"}}; }
json integer() { return {{"type", "integer"}}; }

json object(const std::string& title, json properties) {
  json required = json::array();
  for (const auto& [key, value] : properties.items()) required.push_back(key);
  return {{"title", title}, {"type", "object"}, {"properties", std::move(properties)}, {"required", required}};
}

json array_of(json items) { return {{"type", "array"}, {"items", std::move(items)}}; }

json fixed_numbers(int count) {
  return {{"type", "array"}, {"items", number()}, {"minItems", count}, {"maxItems", count}};
}

json described(json schema, const std::string& description) {
  schema["description"] = description;
  return schema;
}

json vector3(const std::string& title = "foxglove.Vector3") {
  return object(title, {{"x", number()}, {"y", number()}, {"z", number()}});
}

json time_schema(const std::string& title) {
  return object(title, {{"sec", integer()}, {"nsec", {{"type", "integer"}, {"minimum", 0}, {"maximum", 999999999}}}});
}

json color() { return object("foxglove.Color", {{"r", number()}, {"g", number()}, {"b", number()}, {"a", number()}}); }

json pose() {
  return object("foxglove.Pose",
                {{"position", vector3()},
                 {"orientation", object("foxglove.Quaternion",
                                        {{"x", number()}, {"y", number()}, {"z", number()}, {"w", number()}})}});
}

// The primitives this server sends; the others are listed as arrays the server leaves empty.
json scene_update_schema() {
  const json point = vector3("foxglove.Point3");
  json line = object("foxglove.LinePrimitive",
                     {{"type", {{"type", "integer"}, {"enum", {0, 1, 2}}, {"description", "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"}}},
                      {"pose", pose()},
                      {"thickness", number()},
                      {"scale_invariant", {{"type", "boolean"}}},
                      {"points", array_of(point)},
                      {"color", color()},
                      {"colors", array_of(color())},
                      {"indices", array_of(integer())}});
  json arrow = object("foxglove.ArrowPrimitive", {{"pose", pose()},
                                                  {"shaft_length", number()},
                                                  {"shaft_diameter", number()},
                                                  {"head_length", number()},
                                                  {"head_diameter", number()},
                                                  {"color", color()}});
  json cube = object("foxglove.CubePrimitive", {{"pose", pose()}, {"size", vector3()}, {"color", color()}});
  json model = object("foxglove.ModelPrimitive", {{"pose", pose()},
                                                  {"scale", vector3()},
                                                  {"color", color()},
                                                  {"override_color", {{"type", "boolean"}}},
                                                  {"url", {{"type", "string"}}},
                                                  {"media_type", {{"type", "string"}}},
                                                  {"data", {{"type", "string"}, {"contentEncoding", "base64"}}}});
  const json unused = array_of({{"type", "object"}});
  json entity = object("foxglove.SceneEntity",
                       {{"timestamp", time_schema("time")},
                        {"frame_id", {{"type", "string"}}},
                        {"id", {{"type", "string"}}},
                        {"lifetime", time_schema("duration")},
                        {"frame_locked", {{"type", "boolean"}}},
                        {"metadata", array_of(object("foxglove.KeyValuePair",
                                                     {{"key", {{"type", "string"}}}, {"value", {{"type", "string"}}}}))},
                        {"arrows", array_of(arrow)},
                        {"cubes", array_of(cube)},
                        {"spheres", unused},
                        {"cylinders", unused},
                        {"lines", array_of(line)},
                        {"triangles", unused},
                        {"texts", unused},
                        {"models", array_of(model)}});
  json deletion = object("foxglove.SceneEntityDeletion",
                         {{"timestamp", time_schema("time")},
                          {"type", {{"type", "integer"}, {"enum", {0, 1}}, {"description", "0 MATCHING_ID, 1 ALL"}}},
                          {"id", {{"type", "string"}}}});
  return object("foxglove.SceneUpdate", {{"deletions", array_of(deletion)}, {"entities", array_of(entity)}});
}

json grid_schema() {
  json field = object("foxglove.PackedElementField",
                      {{"name", {{"type", "string"}}},
                       {"offset", integer()},
                       {"type", {{"type", "integer"}, {"minimum", 0}, {"maximum", 8}, {"description", "foxglove.NumericType; 7 FLOAT32"}}}});
  return object("foxglove.Grid",
                {{"timestamp", time_schema("time")},
                 {"frame_id", {{"type", "string"}}},
                 {"pose", pose()},
                 {"column_count", integer()},
                 {"cell_size", object("foxglove.Vector2", {{"x", number()}, {"y", number()}})},
                 {"row_stride", integer()},
                 {"cell_stride", integer()},
                 {"fields", array_of(field)},
                 {"data", {{"type", "string"}, {"contentEncoding", "base64"}}}});
}

json mesh_schema() {
  const auto typed_array = [](const std::string& layout) {
    return json{{"type", "string"}, {"contentEncoding", "base64"}, {"description", layout}};
  };
  json schema = object("stealthcov.Mesh",
                       {{"timestamp", time_schema("time")},
                        {"frame_id", {{"type", "string"}}},
                        {"id", {{"type", "string"}}},
                        {"vertex_count", {{"type", "integer"}, {"minimum", 0}}},
                        {"triangle_count", {{"type", "integer"}, {"minimum", 0}}},
                        {"positions", typed_array("float32 little-endian, x y z per vertex (m, frame_id): 12 bytes per vertex")},
                        {"colors", typed_array("uint8 r g b per vertex (sRGB, 255 = 1): 3 bytes per vertex, or empty when the mesh has no colours")},
                        {"indices", typed_array("uint32 little-endian, three vertex indices per triangle: 12 bytes per triangle")}});
  schema["description"] = "A triangle mesh as typed arrays (the live model)";
  return schema;
}

json state_schema() {
  json schema = object(
      "stealthcov.State",
      {{"t", {{"type", "number"}, {"description", "mission time, s"}}},
       {"J", {{"type", "number"}, {"description", "coverage cost"}}},
       {"f_score_5cm", {{"type", {"number", "null"}}, {"description", "F-score at 5 cm of the last evaluation; null before the first or without reconstruction"}}},
       {"stealth_mode", {{"type", "string"}, {"enum", {"off", "paper", "exact"}}}},
       {"outcome", {{"type", "string"}, {"enum", {"optimal", "stealth_relaxed", "fallback"}}}},
       {"deadman", {{"type", "boolean"}, {"description", "no fresh command: u_h = 0"}}},
       {"command", described(fixed_numbers(5), "u_h, the operator's command after deadman, saturation and the virtual drone's safety clip: vx, vy, vz (m/s), wh, wv (rad/s)")},
       {"applied_command", described(fixed_numbers(5), "u_h', the command the drones' average followed (the QP's choice, SPEC 7): vx, vy, vz (m/s), wh, wv (rad/s)")},
       {"human_clipped", {{"type", "boolean"}, {"description", "u_h' differs from u_h: the swarm could not follow the command in full (mode off: a drone's share was clipped at its barrier)"}}},
       {"axis_reseat", {{"type", "number"}, {"description", "rad by which the virtual drone's axis was moved onto the drones' average axis after the restoration (mode exact, where it left more than 1e-12 rad: every camera at a gimbal limit, a large dt); 0 on other steps"}}},
       {"virtual", object("stealthcov.VirtualDrone", {{"position", fixed_numbers(3)}, {"yaw", number()}, {"pitch", number()}})},
       {"holder", {{"type", {"string", "null"}}, {"description", "client id of the control holder"}}},
       {"last_seq", {{"type", "integer"}, {"description", "last accepted command seq of the current lease"}}},
       {"speed", {{"type", "number"}, {"description", "achieved mission seconds per wall second"}}},
       {"finished", {{"type", "boolean"}, {"description", "the mission reached its duration"}}}});
  schema["description"] = "State of the live mission";
  return schema;
}

}  // namespace

const char* topic(LiveChannel channel) {
  switch (channel) {
    case LiveChannel::State: return "/state";
    case LiveChannel::Scene: return "/scene";
    case LiveChannel::Model: return "/model";
    case LiveChannel::Importance: return "/importance";
  }
  return "";
}

const char* schema_name(LiveChannel channel) {
  switch (channel) {
    case LiveChannel::State: return "stealthcov.State";
    case LiveChannel::Scene: return "foxglove.SceneUpdate";
    case LiveChannel::Model: return "stealthcov.Mesh";
    case LiveChannel::Importance: return "foxglove.Grid";
  }
  return "";
}

json schema(LiveChannel channel) {
  switch (channel) {
    case LiveChannel::State: return state_schema();
    case LiveChannel::Scene: return scene_update_schema();
    case LiveChannel::Model: return mesh_schema();
    case LiveChannel::Importance: return grid_schema();
  }
  return {};
}

json operator_command_schema() {
  json schema = object("stealthcov.OperatorCommand",
                       {{"seq", {{"type", "integer"}, {"minimum", 1}, {"description", "sequence number within the lease"}}},
                        {"client", {{"type", "string"}, {"description", "client id of the control holder"}}},
                        {"v", described(fixed_numbers(3), "vx, vy, vz (m/s), as sent (the step's gate saturates them)")},
                        {"w", described(fixed_numbers(2), "wh, wv (rad/s), as sent (the step's gate saturates them)")}});
  schema["description"] = "An operator command the mission applied";
  return schema;
}

}  // namespace stealthcov::io
