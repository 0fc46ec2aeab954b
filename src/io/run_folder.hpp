// The output folder of one run (SPEC.md, "Files a run writes"):
//  - a lock: flock(2) on DIR/emden.lock and on DIR itself, held for the life of the
//    process, so that two runs can never write into one folder at once (also when the
//    lock file is deleted while a run holds it); the file records the holder's pid and
//    the run's identity (a random 64-bit run id that restart files carry too);
//  - ownership: a folder that holds another run's files (snapshots, restart files,
//    energy.txt, summary.json, XDMF) is refused unless this is a restart of that run or
//    the user asked to overwrite (output.overwrite = true), in which case those files are
//    removed first so that two runs never mix;
//  - energy.txt: every row written and flushed with its result checked.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace emden {

// A fresh random run id (16 hex digits).
std::string new_run_id();

class RunFolder {
 public:
  // Creates DIR if missing and takes the lock.  Throws InputError (message without the
  // key; the caller adds it) if the folder cannot be created or another process holds it.
  explicit RunFolder(const std::string& dir);
  ~RunFolder();
  RunFolder(const RunFolder&) = delete;
  RunFolder& operator=(const RunFolder&) = delete;

  const std::string& dir() const { return dir_; }
  // The run id recorded by the last run that held the lock ("" if none or unreadable).
  const std::string& previous_run_id() const { return previous_id_; }
  // Records this run's id (and pid) in the lock file.  A lock file this object created and
  // never claimed is removed again when it is destroyed (a refused run leaves nothing).
  void claim(const std::string& run_id);
  // The run ids the folder's own files state (Restart/run_id of its restart files, run_id
  // of summary.json), for a folder whose lock names no run (copied without it, or deleted).
  std::vector<std::string> run_ids_in_files() const;

  // Files of a run in the folder (names only, sorted).
  std::vector<std::string> run_files() const;
  // The same for any folder, without taking its lock (none if it does not exist).
  static std::vector<std::string> run_files_in(const std::string& dir);
  void remove_run_files() const;
  // Restart files numbered >= first (left over from a later point of the same run, which
  // a restart from an earlier file re-runs).
  void remove_restart_files_from(std::int64_t first) const;
  // Keep only restart files numbered in [lo, hi]; others below lo are removed.
  void prune_restart_files_below(std::int64_t lo) const;

 private:
  std::string dir_;
  std::string previous_id_;
  int fd_ = -1, dir_fd_ = -1;
  bool created_lock_ = false, claimed_ = false;
};

// energy.txt: an open file whose every write is checked.
class EnergyLog {
 public:
  EnergyLog() = default;
  ~EnergyLog();
  EnergyLog(const EnergyLog&) = delete;
  EnergyLog& operator=(const EnergyLog&) = delete;

  // append: keep an existing file (a restart); otherwise start it with `header`.
  // Throws RunFailure naming the path.
  void open(const std::string& path, const std::string& header, bool append);
  // Writes one line (with its newline) and flushes; throws RunFailure naming the path.
  void write_line(const std::string& line);
  void close();
  bool is_open() const { return f_ != nullptr; }

  // Keeps the comment lines and the rows whose step (second column) is <= step; the
  // rest will be re-run.  A file without the header line (a garbage file) gets `header`
  // first.  Written to a temporary file and renamed.  Returns whether the row of `step`
  // itself was cut short (dropped: the caller writes it again).  Throws RunFailure.
  static bool trim_after_step(const std::string& path, std::int64_t step, const std::string& header);

 private:
  std::FILE* f_ = nullptr;
  std::string path_;
};

}  // namespace emden
