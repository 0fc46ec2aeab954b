// Helpers shared by the tests that run the real binary or read and write files.
#pragma once

#include <stdlib.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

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

// Writes `text` to `path` (replacing it) and gives the path back.
inline std::string write_text(const std::string& path, const std::string& text) {
  std::ofstream(path) << text;
  return path;
}

// The exit status of a shell command (-1 if it did not exit normally).
inline int shell_status(const std::string& cmd) {
  const int raw = std::system(cmd.c_str());
  return WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
}

// A new empty folder in the system's temporary folder, removed with all it holds when the
// object goes (also when an assertion ends the test early).
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "emden") {
    const std::string tmpl = (std::filesystem::temp_directory_path() / (prefix + "_XXXXXX")).string();
    std::vector<char> buf(tmpl.begin(), tmpl.end());
    buf.push_back('\0');
    if (!mkdtemp(buf.data())) throw std::runtime_error("mkdtemp failed for " + tmpl);
    dir_ = buf.data();
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& str() const { return dir_; }
  // The path of `name` (a file or folder, possibly below a subfolder) inside this folder.
  std::string file(const std::string& name) const { return dir_ + "/" + name; }
  std::string write(const std::string& name, const std::string& text) const { return write_text(file(name), text); }

 private:
  std::string dir_;
};

}  // namespace emden_test
