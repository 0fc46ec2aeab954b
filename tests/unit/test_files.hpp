// Helpers shared by the tests that run the real binary or read the files a run writes.
#pragma once

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>

namespace emden_test {

// The binary under test: $EMDEN_BIN (make unit sets it), else bin/emden.
inline std::string emden_bin() {
  const char* b = std::getenv("EMDEN_BIN");
  return b ? b : "bin/emden";
}

// A whole file as bytes ("" if it cannot be read).
inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

}  // namespace emden_test
