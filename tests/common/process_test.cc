#include "common/process.h"

#include <chrono>
#include <csignal>
#include <optional>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>
#include <signal.h>

#include "tests/test_support.h"

namespace cranepick {
namespace {

using std::chrono::milliseconds;

/// Blocks (or ignores) SIGTERM in this thread for the scope, as the daemons do, and restores it.
class SigtermTakenAway {
 public:
  explicit SigtermTakenAway(bool ignore) : ignore_(ignore) {
    sigset_t term;
    sigemptyset(&term);
    sigaddset(&term, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &term, &old_mask_);
    if (ignore_) old_handler_ = std::signal(SIGTERM, SIG_IGN);
  }
  ~SigtermTakenAway() {
    if (ignore_) std::signal(SIGTERM, old_handler_);
    pthread_sigmask(SIG_SETMASK, &old_mask_, nullptr);
  }
  SigtermTakenAway(const SigtermTakenAway&) = delete;
  SigtermTakenAway& operator=(const SigtermTakenAway&) = delete;

 private:
  bool ignore_;
  sigset_t old_mask_{};
  void (*old_handler_)(int) = SIG_DFL;
};

int StopSleepingChild(const testing::TempDir& scratch) {
  ChildOptions options;
  options.search_path = true;
  ChildProcess child("sleep", {"30"}, scratch / "sleep.log", options);
  EXPECT_FALSE(child.WaitFor(milliseconds(50)).has_value()) << "sleep 30 ended at once";
  // A child that still had SIGTERM blocked would outlive the grace and need SIGKILL (128 + 9).
  return child.Stop(milliseconds(3000));
}

TEST(ChildProcess, StartsWithSigtermUnblockedWhenTheParentBlocksIt) {
  const testing::TempDir scratch;
  const SigtermTakenAway blocked(/*ignore=*/false);
  EXPECT_EQ(StopSleepingChild(scratch), 128 + SIGTERM);
}

TEST(ChildProcess, StartsWithSigtermAtItsDefaultWhenTheParentIgnoresIt) {
  const testing::TempDir scratch;
  const SigtermTakenAway ignored(/*ignore=*/true);
  EXPECT_EQ(StopSleepingChild(scratch), 128 + SIGTERM);
}

// A child that does not exit fails the wait by name, within its bound, and is not left behind.
TEST(ChildProcess, WaitIsBoundedAndNamesTheChild) {
  const testing::TempDir scratch;
  ChildOptions options;
  options.search_path = true;
  ChildProcess child("sleep", {"30"}, scratch / "sleep.log", options);
  try {
    child.Wait(milliseconds(200));
    FAIL() << "Wait returned for a child that sleeps 30 s";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("sleep (pid "), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("did not exit within 200 ms"), std::string::npos)
        << e.what();
  }
  EXPECT_FALSE(child.Running());
  EXPECT_EQ(child.Wait(milliseconds(10)), 128 + SIGKILL);
}

TEST(ChildProcess, AProgramThatIsNotThereIsNamed) {
  const testing::TempDir scratch;
  try {
    ChildProcess child(scratch / "no-such-program", {}, scratch / "log");
    // posix_spawn may report a missing file as the child's exit (127) rather than an error.
    EXPECT_EQ(child.WaitFor(milliseconds(5000)), std::optional<int>(127));
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("no-such-program"), std::string::npos) << error.what();
  }
}

}  // namespace
}  // namespace cranepick
