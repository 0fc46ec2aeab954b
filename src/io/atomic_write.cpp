// Atomic file writes (atomic_write.hpp).
#include "io/atomic_write.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "parallel/comm.hpp"
#include "util/signals.hpp"

namespace emden {

namespace {

// fsync tmp, rename it over path and make the rename durable; "" or the reason it failed
// (tmp is then unlinked).
std::string sync_and_rename(const std::string& tmp, const std::string& path) {
  const int fd = ::open(tmp.c_str(), O_RDONLY);
  if (fd >= 0) {
    const int rc = ::fsync(fd);
    const int err = errno;
    ::close(fd);
    if (rc != 0) {
      ::unlink(tmp.c_str());
      return "fsync " + tmp + ": " + std::strerror(err);
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    ::unlink(tmp.c_str());
    return "rename " + tmp + ": " + std::strerror(err);
  }
  // Make the rename itself durable (best effort).
  const std::size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    (void)::fsync(dfd);
    ::close(dfd);
  }
  return "";
}

// "" if the file system holding `file` has room for data_bytes of datasets plus the file's
// metadata (at most 256 KiB and 2%: about 35 kB for 2000 particles), else why not.
std::string check_free_space(const std::string& file, double data_bytes) {
  const std::size_t slash = file.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : file.substr(0, slash));
  struct statvfs fs;
  if (::statvfs(dir.c_str(), &fs) != 0) return "";  // unknown: let the write find out
  const double free_b = static_cast<double>(fs.f_bavail) * static_cast<double>(fs.f_frsize);
  const double need = 1.02 * data_bytes + 262144.0;
  if (free_b >= need) return "";
  char buf[160];
  std::snprintf(buf, sizeof buf, "No space left on device (about %.3g MB needed, %.3g MB free)", need / 1e6, free_b / 1e6);
  return buf;
}

// Every rank of a collective write stops at once with exit 1, after `message` (printed by
// the rank that has it).  For failures after the file was created: parallel HDF5 1.10 can
// neither close such a file (its metadata flush fails on one rank and leaves the others in
// mismatched barriers inside the library) nor leave it open through MPI_Finalize (its
// finalize hook closes every open file, collectively, and hangs the same way), so the
// process must not return.
[[noreturn]] void stop_every_rank(const std::string& message) {
  ignore_signals_while_stopping();  // (another rank's abort may signal this one)
  std::fprintf(stderr, "emden: error: %s\n", message.c_str());
  std::fflush(stderr);
  Comm::abort_all(1);
}

// The collective form of write_atomically: all ranks write the temporary file together;
// rank 0 alone flushes and renames it.  A write that would not fit is refused before
// anything is created (an ordinary error on every rank); a failure after that ends every
// rank (stop_every_rank): an agreed one (a dataset transfer or the creation failed on some
// rank) once rank 0 has removed the temporary file, any other (met by one rank alone: out of
// memory, say, while the others wait in a collective call) at once.
void write_collectively(const std::string& path, const std::string& tmp, const char* what,
                        const std::function<void(hid_t)>& body, const h5::Writers& w, double data_bytes) {
  const std::string head = path + ": cannot write " + what + ": ";
  // A collective file whose data went in but whose closing metadata flush fails on one rank
  // (a disk filled up just then) hangs the ranks inside HDF5: refuse a write that would not
  // fit.  Another process filling the disk during the write remains a risk (docs/mpi.md, "Errors and signals").
  std::string err;
  if (w.root()) err = check_free_space(tmp, data_bytes);
  err = h5::first_error(err, w);
  if (!err.empty()) throw std::runtime_error(head + err);
  try {
    h5::Id file = h5::create_file(tmp, w);
    try {
      body(file);
    } catch (...) {
      (void)file.release();  // never closed (see stop_every_rank)
      throw;
    }
    file.close("cannot close (flush) the file");
  } catch (const h5::AgreedError& e) {
    err = e.what();
  } catch (const std::exception& e) {
    stop_every_rank(head + e.what());
  }
  if (!err.empty()) {
    if (w.root()) ::unlink(tmp.c_str());
    (void)h5::first_error("", w);  // a barrier: no rank aborts before rank 0 has unlinked
    if (w.root()) stop_every_rank(head + err);
    (void)h5::first_error("", w);  // rank 0 never joins: this waits for its abort
    Comm::abort_all(1);
  }
  if (w.root()) err = sync_and_rename(tmp, path);
  err = h5::first_error(err, w);
  if (!err.empty()) throw std::runtime_error(head + err);  // the file was closed: a clean error
}

}  // namespace

void write_atomically(const std::string& path, const char* what, const std::function<void(hid_t)>& body,
                      const h5::Writers& w, double data_bytes) {
  h5::quiet();
  const std::string tmp = path + ".tmp";
  if (w.collective()) {
    write_collectively(path, tmp, what, body, w, data_bytes);
    return;
  }
  try {
    h5::Id file = h5::create_file(tmp);
    body(file);
    file.close("cannot close (flush) the file");
  } catch (const std::exception& e) {
    ::unlink(tmp.c_str());  // unlink, not remove: never delete a directory of that name
    throw std::runtime_error(path + ": cannot write " + what + ": " + e.what());
  }
  const std::string err = sync_and_rename(tmp, path);
  if (!err.empty()) throw std::runtime_error(path + ": cannot write " + what + ": " + err);
}

}  // namespace emden
