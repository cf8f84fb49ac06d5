// What a Foxglove client sends the server over its WebSocket: text frames (subscribe, advertise,
// ...) and binary client message data frames (control requests, operator commands). The decoders
// are noexcept, so an exception is a crash; a decoded command must be finite.
#include <cstddef>
#include <cstdint>
#include <map>
#include <span>
#include <string_view>
#include <variant>

#include "stealthcov/serve/client_messages.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace stealthcov::serve;
  static const std::map<std::uint32_t, ClientTopic> kAdvertised{{1, ClientTopic::Command},
                                                                {2, ClientTopic::Control}};
  (void)decode_text_message(std::string_view(reinterpret_cast<const char*>(data), size));
  const BinaryMessage message = decode_binary_message(std::span(data, size), kAdvertised);
  if (const auto* command = std::get_if<OperatorCommand>(&message); command && !command->value.allFinite()) {
    __builtin_trap();
  }
  return 0;
}
