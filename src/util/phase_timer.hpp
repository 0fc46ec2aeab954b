// Wall-clock seconds per phase of a run (tree, density, gravity, forces, integrate, io),
// for summary.json and the benchmarks.
#pragma once

#include <chrono>
#include <map>
#include <string>

namespace emden {

using PhaseSeconds = std::map<std::string, double>;

// Adds the lifetime of the object to acc[name].
class PhaseTimer {
 public:
  PhaseTimer(PhaseSeconds& acc, const char* name)
      : acc_(acc), name_(name), t0_(std::chrono::steady_clock::now()) {}
  ~PhaseTimer() {
    acc_[name_] += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }
  PhaseTimer(const PhaseTimer&) = delete;
  PhaseTimer& operator=(const PhaseTimer&) = delete;

 private:
  PhaseSeconds& acc_;
  const char* name_;
  std::chrono::steady_clock::time_point t0_;
};

}  // namespace emden
