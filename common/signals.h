#pragma once

/// @file
/// The daemons' shutdown signals (graspd, crane-sequencer, crane-sim world): SIGINT and SIGTERM
/// are taken by the main thread with sigtimedwait, never by a handler on a random thread.

#include <signal.h>

namespace cranepick {

/// Blocks SIGINT and SIGTERM in the calling thread and returns that set for sigtimedwait. Call it
/// first in main(), before any thread starts (Cyclone's, Asio's, OpenBLAS's own are started later
/// and inherit the mask), so that only the main thread ever sees them.
inline sigset_t BlockTerminationSignals() {
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  return signals;
}

}  // namespace cranepick
