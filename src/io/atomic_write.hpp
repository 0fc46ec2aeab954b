// Atomic file writes: every file is written to "<path>.tmp", flushed to disk and renamed
// over <path>, so a crash never leaves a partial file and an existing file is replaced only
// by a complete one.  Collective writers (parallel HDF5) write the temporary file together
// and rank 0 renames it.
#pragma once

#include <functional>
#include <string>

#include <hdf5.h>

#include "io/hdf5_util.hpp"

namespace emden {

// Writes `what` (for messages: "snapshot", "restart file") through body(file) into
// "<path>.tmp", then fsync and rename.  data_bytes: the size of the datasets, for the
// free-space check of collective writes.  Throws std::runtime_error naming the path; the
// temporary file is removed and an existing <path> is left untouched.
void write_atomically(const std::string& path, const char* what, const std::function<void(hid_t)>& body,
                      const h5::Writers& w, double data_bytes);

}  // namespace emden
