// SIGINT, SIGTERM and SIGHUP (a batch job losing its terminal) stop a run.  The flag is
// process-wide by nature of signals; it is the only mutable global in emden.
//
// Two modes:
//  - immediate (from start-up until the run loop begins): there is no state worth a
//    checkpoint yet (initial conditions, relaxation), so the handler prints one line and
//    leaves at once with status 128+N; nothing in output.dir has been written yet.
//  - deferred (the run loop): the handler only records the signal; the loop honours it at
//    the end of the step (writes a checkpoint, then exits 128+N).  A second signal while
//    the first is pending leaves at once (the previous restart files stay valid).
//  - stopping (after an error, on the way to exit or MPI_Abort): signals are ignored, so
//    that the SIGTERM Open MPI sends when another rank aborts first neither promises a
//    restart file nor cuts off this rank's error line.
#pragma once

namespace emden {

void install_signal_handlers();   // immediate mode
void defer_signals();             // switch to deferred mode (a pending signal is kept)
int pending_signal();             // 0 if none
void clear_pending_signal();
void ignore_signals_while_stopping();  // stopping mode (async-signal-safe flag only)

}  // namespace emden
