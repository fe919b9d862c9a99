#include "common/realtime.h"

#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

namespace cranepick {
namespace {

using ::testing::HasSubstr;

TEST(Realtime, PriorityZeroAsksForNothing) {
  const RealtimeResult r = MakeThreadRealtime(0);
  EXPECT_FALSE(r.granted);
  EXPECT_THAT(r.message, HasSubstr("off"));
  EXPECT_EQ(sched_getscheduler(0), SCHED_OTHER);
}

TEST(Realtime, OutOfRangePriorityIsRefusedByName) {
  for (const int priority : {-1, 100}) {
    const RealtimeResult r = MakeThreadRealtime(priority);
    EXPECT_FALSE(r.granted);
    EXPECT_THAT(r.message, HasSubstr("1..99"));
  }
}

// On a thread of its own (the test's main thread keeps its scheduling): the policy the kernel
// reports afterwards is the one the result claims.
TEST(Realtime, ResultMatchesTheThreadsPolicy) {
  RealtimeResult r;
  int policy = -1;
  std::thread worker([&] {
    r = MakeThreadRealtime(1);
    sched_param param{};
    pthread_getschedparam(pthread_self(), &policy, &param);
  });
  worker.join();
  if (r.granted) {
    EXPECT_EQ(policy, SCHED_FIFO);
    EXPECT_EQ(r.message, "SCHED_FIFO priority 1");
  } else {
    EXPECT_EQ(policy, SCHED_OTHER);
    EXPECT_THAT(r.message, HasSubstr("LimitRTPRIO=1"));
  }
}

// Without a grant (a child that drops CAP_SYS_NICE by becoming an ordinary user, RLIMIT_RTPRIO
// 0), the refusal names its reason and the grant to ask for.
TEST(Realtime, RefusalWithoutGrantSaysWhatToGrant) {
  if (geteuid() != 0) GTEST_SKIP() << "needs root to become an unprivileged user";
  int pipe_fds[2];
  ASSERT_EQ(pipe(pipe_fds), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    close(pipe_fds[0]);
    const rlimit none{0, 0};
    setrlimit(RLIMIT_RTPRIO, &none);
    if (setgid(65534) != 0 || setuid(65534) != 0) _exit(3);
    const RealtimeResult r = MakeThreadRealtime(10);
    const std::string out = (r.granted ? "1" : "0") + r.message;
    if (write(pipe_fds[1], out.data(), out.size()) < 0) _exit(4);
    _exit(0);
  }
  close(pipe_fds[1]);
  char buffer[512] = {};
  const ssize_t n = read(pipe_fds[0], buffer, sizeof buffer - 1);
  close(pipe_fds[0]);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0);
  ASSERT_GT(n, 0);
  const std::string out(buffer, static_cast<std::size_t>(n));
  EXPECT_EQ(out[0], '0');
  EXPECT_THAT(out, HasSubstr("not granted"));
  EXPECT_THAT(out, HasSubstr("LimitRTPRIO=10"));
}

}  // namespace
}  // namespace cranepick
