#include "io/run_folder.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <nlohmann/json.hpp>

#include "io/hdf5_util.hpp"
#include "io/input_file.hpp"
#include "util/errors.hpp"

namespace emden {

namespace fs = std::filesystem;

namespace {

constexpr const char* kLockName = "emden.lock";

bool starts_with(const std::string& s, const char* p) { return s.rfind(p, 0) == 0; }
bool ends_with(const std::string& s, const std::string& e) {
  return s.size() >= e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0;
}

// Files a run writes (and their temporaries).
bool is_run_file(const std::string& name) {
  std::string n = name;
  if (ends_with(n, ".tmp")) n.resize(n.size() - 4);
  if (n == "energy.txt" || n == "summary.json") return true;
  if (ends_with(n, ".xmf")) return true;
  return (starts_with(n, "snapshot_") || starts_with(n, "restart_")) && ends_with(n, ".hdf5");
}

// restart_NNNN.hdf5 -> NNNN, or -1.
std::int64_t restart_number(const std::string& name) {
  if (!starts_with(name, "restart_") || !ends_with(name, ".hdf5")) return -1;
  const std::string digits = name.substr(8, name.size() - 8 - 5);
  if (digits.empty() || !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return -1;
  return std::stoll(digits);
}

std::string read_small_file(int fd) {
  std::string s(256, '\0');
  const ssize_t k = pread(fd, s.data(), s.size(), 0);
  s.resize(k > 0 ? static_cast<std::size_t>(k) : 0);
  return s;
}

std::string field(const std::string& text, const std::string& key) {
  std::istringstream in(text);
  std::string k, v;
  while (in >> k >> v)
    if (k == key) return v;
  return "";
}

}  // namespace

std::string new_run_id() {
  std::random_device rd;
  const std::uint64_t v = (static_cast<std::uint64_t>(rd()) << 32) ^ rd();
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

RunFolder::RunFolder(const std::string& dir) : dir_(dir) {
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec || !fs::is_directory(dir_)) throw InputError("cannot create folder '" + dir_ + "'");
  // The folder itself is locked too: deleting emden.lock does not free a running run's folder.
  // (a file system without flock on folders: the lock file alone, as before)
  dir_fd_ = ::open(dir_.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dir_fd_ >= 0 && flock(dir_fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    ::close(dir_fd_);
    dir_fd_ = -1;
    if (err == EWOULDBLOCK)
      throw InputError("folder '" + dir_ + "' is in use by another run (its emden.lock was removed while it runs)");
  }
  const std::string lock = (fs::path(dir_) / kLockName).string();
  created_lock_ = !fs::exists(lock, ec);
  fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0 && dir_fd_ >= 0) {
    ::close(dir_fd_);  // (a throwing constructor runs no destructor)
    dir_fd_ = -1;
  }
  if (fd_ < 0) throw InputError("cannot write into folder '" + dir_ + "': " + std::strerror(errno));
  if (flock(fd_, LOCK_EX | LOCK_NB) != 0) {
    const std::string text = read_small_file(fd_);
    ::close(fd_);
    fd_ = -1;
    if (dir_fd_ >= 0) ::close(dir_fd_);
    dir_fd_ = -1;
    std::string pid = field(text, "pid");
    throw InputError("folder '" + dir_ + "' is in use by another run (process " + (pid.empty() ? "unknown" : pid) +
                     ", lock " + lock + ")");
  }
  previous_id_ = field(read_small_file(fd_), "run_id");
}

RunFolder::~RunFolder() {
  if (fd_ >= 0) {
    if (created_lock_ && !claimed_) ::unlink((fs::path(dir_) / kLockName).c_str());  // (still holding it)
    ::close(fd_);  // releases the flock
  }
  if (dir_fd_ >= 0) ::close(dir_fd_);  // the folder's lock last
}

void RunFolder::claim(const std::string& run_id) {
  std::ostringstream s;
  s << "pid " << ::getpid() << "\nrun_id " << run_id << "\n";
  const std::string text = s.str();
  if (ftruncate(fd_, 0) != 0 || pwrite(fd_, text.data(), text.size(), 0) != static_cast<ssize_t>(text.size()))
    throw RunFailure((fs::path(dir_) / kLockName).string() + ": cannot write: " + std::strerror(errno));
  previous_id_ = run_id;
  claimed_ = true;
}

std::vector<std::string> RunFolder::run_ids_in_files() const {
  std::vector<std::string> ids;
  for (const std::string& name : run_files()) {
    const std::string file = (fs::path(dir_) / name).string();
    try {
      if (name == "summary.json") {
        std::ifstream in(file);
        const nlohmann::json j = nlohmann::json::parse(in);
        if (j.contains("run_id") && j["run_id"].is_string()) ids.push_back(j["run_id"].get<std::string>());
      } else if (restart_number(name) >= 0) {
        h5::Id f = io_detail::open_input(file);
        if (!h5::is_group(f, "Restart")) continue;
        h5::Id g = h5::open_group(f, "Restart");
        if (h5::has_attr(g, "run_id")) ids.push_back(h5::read_attr_string(g, "run_id"));
      }
    } catch (const std::exception&) {
      // (an unreadable file states no run)
    }
  }
  return ids;
}

std::vector<std::string> RunFolder::run_files() const {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir_)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && is_run_file(name)) out.push_back(name);
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::string> RunFolder::run_files_in(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (e.is_regular_file() && is_run_file(name)) out.push_back(name);
  }
  std::sort(out.begin(), out.end());
  return out;
}

void RunFolder::remove_run_files() const {
  for (const std::string& name : run_files()) fs::remove(fs::path(dir_) / name);
}

void RunFolder::remove_restart_files_from(std::int64_t first) const {
  for (const std::string& name : run_files())
    if (restart_number(name) >= first) fs::remove(fs::path(dir_) / name);
}

void RunFolder::prune_restart_files_below(std::int64_t lo) const {
  for (const std::string& name : run_files()) {
    const std::int64_t k = restart_number(name);
    if (k >= 0 && k < lo) fs::remove(fs::path(dir_) / name);
  }
}

// ------------------------------------------------------------------ energy.txt

EnergyLog::~EnergyLog() {
  if (f_) std::fclose(f_);
}

void EnergyLog::open(const std::string& path, const std::string& header, bool append) {
  close();
  path_ = path;
  const bool keep = append && fs::exists(path);
  f_ = std::fopen(path.c_str(), keep ? "a" : "w");
  if (!f_) throw RunFailure(path + ": cannot write: " + std::strerror(errno));
  if (!keep) write_line(header);
}

void EnergyLog::write_line(const std::string& line) {
  errno = 0;
  const bool ok = std::fputs(line.c_str(), f_) >= 0 && std::fputc('\n', f_) != EOF && std::fflush(f_) == 0 &&
                  !std::ferror(f_);
  if (!ok) {
    const int err = errno;
    throw RunFailure(path_ + ": cannot write: " + (err ? std::strerror(err) : "write error"));
  }
}

void EnergyLog::close() {
  if (!f_) return;
  const int rc = std::fclose(f_);
  f_ = nullptr;
  if (rc != 0) throw RunFailure(path_ + ": cannot write: " + std::strerror(errno));
}

bool EnergyLog::trim_after_step(const std::string& path, std::int64_t step, const std::string& header) {
  if (!fs::exists(path)) return false;
  std::ifstream in(path);
  std::ostringstream kept;
  std::string line;
  auto count_words = [](const std::string& l) {
    std::istringstream ls(l);
    std::string w;
    std::size_t k = 0;
    while (ls >> w) ++k;
    return k;
  };
  const std::size_t columns = count_words(header) - 1;  // "# time step ..."
  bool has_header = false, cut_at_step = false;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') {
      if (line == header) has_header = true;
      kept << line << "\n";
      continue;
    }
    std::istringstream ls(line);
    double t;
    long long s;
    const bool parsed = static_cast<bool>(ls >> t >> s);
    // A row cut short by a crash (SIGKILL while appending) has fewer columns: dropped (and,
    // at the restart step itself, written again by the caller).
    if (count_words(line) != columns) {
      if (parsed && s == step) cut_at_step = true;
      continue;
    }
    if (parsed && s <= step) kept << line << "\n";
  }
  const std::string text = has_header ? kept.str() : header + "\n" + kept.str();
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << text;
    out.flush();
    if (!out) {
      std::error_code ec;
      fs::remove(tmp, ec);
      throw RunFailure(tmp + ": cannot write");
    }
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw RunFailure(path + ": cannot replace: " + ec.message());
  return cut_at_step;
}

}  // namespace emden
