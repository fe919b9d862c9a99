#include "common/realtime.h"

#include <cerrno>
#include <cstring>

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

namespace cranepick {

RealtimeResult MakeThreadRealtime(int priority) {
  if (priority == 0) return {false, "real-time scheduling off (priority 0)"};
  const std::string asked = "SCHED_FIFO priority " + std::to_string(priority);
  if (priority < kMinRealtimePriority || priority > kMaxRealtimePriority) {
    return {false, asked + " refused: the priority must lie in 1..99"};
  }
  sched_param param{};
  param.sched_priority = priority;
  const int error = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
  if (error != 0) {
    return {false, asked + " not granted (" + std::strerror(error) +
                       "): the thread runs with ordinary scheduling; grant LimitRTPRIO=" +
                       std::to_string(priority) + " or CAP_SYS_NICE"};
  }
  return {true, asked};
}

RealtimeResult LockProcessMemory() {
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    const int error = errno;
    return {false, std::string("memory not locked (") + std::strerror(error) +
                       "): pages may be swapped out; grant LimitMEMLOCK= or CAP_IPC_LOCK"};
  }
  return {true, "memory locked (mlockall)"};
}

}  // namespace cranepick
