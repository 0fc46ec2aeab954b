#include "util/signals.hpp"

#include <unistd.h>

#include <csignal>
#include <cstring>
#include <initializer_list>

namespace emden {

namespace {
volatile std::sig_atomic_t g_signal = 0;
volatile std::sig_atomic_t g_deferred = 0;
volatile std::sig_atomic_t g_stopping = 0;

// Async-signal-safe: only write(2) and _exit(2).
void say(const char* s) {
  const ssize_t r = write(STDERR_FILENO, s, std::strlen(s));
  (void)r;
}

extern "C" void on_signal(int sig) {
  if (g_stopping) return;
  if (g_deferred) {
    if (g_signal == 0) {
      g_signal = sig;
      say("emden: signal received: a restart file is written at the end of this step (signal again to stop "
          "at once without one)\n");
      return;
    }
    say("emden: second signal: stopping at once, no restart file written for the current step\n");
    _exit(128 + sig);
  }
  const char* name = sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : sig == SIGHUP ? "SIGHUP"
                   : sig == SIGUSR1 ? "SIGUSR1" : "signal";
  say("emden: ");
  say(name);
  say(" before the first step: no checkpoint to write yet (nothing written), stopping\n");
  _exit(128 + sig);
}
}  // namespace

void install_signal_handlers() {
  struct sigaction sa;
  std::memset(&sa, 0, sizeof sa);
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  // SIGUSR1 as well: Open MPI's mpirun passes it on to every rank (SIGTERM it does not).
  for (int sig : {SIGINT, SIGTERM, SIGHUP, SIGUSR1}) sigaction(sig, &sa, nullptr);
}

void defer_signals() { g_deferred = 1; }
int pending_signal() { return g_signal; }
void clear_pending_signal() { g_signal = 0; }
void ignore_signals_while_stopping() { g_stopping = 1; }

}  // namespace emden
