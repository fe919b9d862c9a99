#pragma once
/// Real-time scheduling for a control thread, as ros2_control's control node asks for it:
/// SCHED_FIFO at a priority, and the process's memory locked so that a page fault never stalls a
/// cycle. Both need a grant (the unit's LimitRTPRIO= and LimitMEMLOCK=, or CAP_SYS_NICE /
/// CAP_IPC_LOCK); where it is missing the thread runs on with ordinary scheduling and the result
/// says why, for the log.

#include <string>

namespace cranepick {

struct RealtimeResult {
  bool granted = false;
  std::string message;  ///< what was asked and what came of it, one line
};

/// Lowest and highest priority MakeThreadRealtime accepts (Linux's SCHED_FIFO range).
inline constexpr int kMinRealtimePriority = 1;
inline constexpr int kMaxRealtimePriority = 99;

/// Puts the calling thread under SCHED_FIFO at `priority` (1..99); 0 asks for nothing ("off").
/// Never throws: a refusal (EPERM without a grant) comes back as granted = false with the reason.
RealtimeResult MakeThreadRealtime(int priority);

/// mlockall(MCL_CURRENT | MCL_FUTURE): the whole process stays in RAM. Same contract.
RealtimeResult LockProcessMemory();

}  // namespace cranepick
