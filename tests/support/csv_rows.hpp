#pragma once
// A CSV the program wrote (timeseries.csv and the like) read back for tests.
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace stealthcov::test_support {

// The rows of a CSV as maps from column name to field.
inline std::vector<std::map<std::string, std::string>> csv_rows(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::stringstream names(line);
  for (std::string name; std::getline(names, name, ',');) header.push_back(name);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    std::stringstream fields(line);
    std::map<std::string, std::string>& row = rows.emplace_back();
    std::string field;
    for (std::size_t k = 0; k < header.size() && std::getline(fields, field, ','); ++k) row[header[k]] = field;
  }
  return rows;
}

}  // namespace stealthcov::test_support
