// Writes the files tests/mcap/independent_reader.mjs reads with Foxglove's own MCAP reader:
// OUT_DIR/sample.mcap (three channels, 600 messages in many zstd chunks) and OUT_DIR/recovered.mcap
// (sample.mcap cut at 60 %, as a SIGKILL would leave it, then recovered).
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <string>
#include <vector>

#include "stealthcov/io/mcap.hpp"

int main(int argc, char** argv) {
  namespace fs = std::filesystem;
  using namespace stealthcov::io;
  if (argc != 2) {
    std::cerr << "usage: mcap_write_sample OUT_DIR\n";
    return 2;
  }
  const fs::path dir = argv[1];
  fs::create_directories(dir);
  {
    McapWriter writer(dir / "sample.mcap", {.chunk_size = 2048});
    const auto state = writer.add_schema("stealthcov.State", "jsonschema", R"({"type":"object"})");
    const std::uint16_t channels[] = {writer.add_channel(state, "/state", "json", {{"rate", "20"}}),
                                      writer.add_channel(state, "/scene", "json"),
                                      writer.add_channel(0, "/operator/command", "json")};
    for (int k = 0; k < 600; ++k) {
      const int c = k % 3;
      writer.write(channels[c], 1'000'000ull * static_cast<std::uint64_t>(k),
                   R"({"channel":)" + std::to_string(c) + R"(,"k":)" + std::to_string(k) + "}");
    }
  }
  std::ifstream in(dir / "sample.mcap", std::ios::binary);
  const std::vector<char> bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  std::ofstream(dir / "cut.mcap", std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size() * 6 / 10));
  const McapContents kept = recover_mcap(dir / "cut.mcap", dir / "recovered.mcap");
  std::cout << R"({"sample_messages":600,"recovered_messages":)" << kept.messages.size() << "}\n";
  return 0;
}
