// on_root's body (included by comm.hpp).
#pragma once

#include <exception>
#include <string>

#include "util/errors.hpp"

namespace emden {

template <class F>
void on_root(const Comm& comm, F&& io) {
  int code = 0;  // 0 done, 1 RunFailure, 2 InputError, 3 other
  std::string what;
  if (comm.size() == 1) {  // one process: exceptions pass through untouched
    io();
    return;
  }
  if (comm.root()) {
    try {
      io();
    } catch (const InputError& e) {
      code = 2, what = e.what();
    } catch (const RunFailure& e) {
      code = 1, what = e.what();
    } catch (const std::exception& e) {
      code = 3, what = e.what();
    } catch (...) {
      code = 3, what = "unknown error";
    }
  }
  comm.broadcast(code);
  if (code == 0) return;
  comm.broadcast(what);
  if (code == 2) throw InputError(what);
  if (code == 1) throw RunFailure(what);
  throw std::runtime_error(what);
}

}  // namespace emden
