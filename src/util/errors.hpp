// The two kinds of failure main() turns into exit statuses (SPEC.md, "Exit status"):
// InputError (util/params.hpp) is bad input, exit 2; RunFailure is a run that cannot go
// on (non-finite values, time-step collapse, an output that cannot be written), exit 1.
#pragma once

#include <stdexcept>

#include "util/params.hpp"

namespace emden {

struct RunFailure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace emden
