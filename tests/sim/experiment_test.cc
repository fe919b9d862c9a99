#include "sim/experiment/experiment.h"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <sstream>
#include <vector>

#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace cranepick::sim {
namespace {

AttemptRecord Attempt(int number, const std::string& actual, const std::string& commanded,
                      std::optional<bool> delivered, double cycle_s = 40.0) {
  AttemptRecord a;
  a.attempt = number;
  a.actual_outcome = actual;
  a.commanded_outcome = commanded;
  a.delivered = delivered;
  a.cycle_time_s = cycle_s;
  return a;
}

TEST(ExperimentTest, TheRestLevelIsTheLeastValueHeldForAWhileNotTheLeastSample) {
  // 500 ms samples of graspd: requests swing it up, a trim brings it down, a frame's buffers
  // come and go; 150 is a single moment, 160 and 170 are held.
  const std::vector<long> samples = {180, 170, 170, 170, 185, 150, 160, 160, 160, 160, 190, 160};
  EXPECT_EQ(RestLevelKb(samples), 160);
  EXPECT_EQ(RestLevelKb(samples, 5), std::nullopt) << "nothing held for five samples";
  EXPECT_EQ(RestLevelKb({150, 160, 160, 150, 160, 160}), std::nullopt)
      << "held twice, never three in a row";
  EXPECT_EQ(RestLevelKb({}), std::nullopt);
}

TEST(ExperimentTest, RestGrowthComparesTheLastThirdWithTheMiddleNotTheSettling) {
  // Nine piles: the first three settle from higher levels; a pile that rests higher now and
  // then does not move a median.
  EXPECT_EQ(RestGrowthKb({170, 165, 162, 160, 160, 168, 160, 161, 160}), 0);
  // A leak of 100 kB a pile raises every level: 300 kB between the thirds' medians, three piles
  // apart.
  std::vector<long> leaking;
  for (long pile = 0; pile < 9; ++pile) leaking.push_back(160'000 + 100 * pile);
  EXPECT_EQ(RestGrowthKb(leaking), 300);
  EXPECT_EQ(RestGrowthKb({160, 170}), 0) << "fewer than three levels";
}

TEST(ExperimentTest, HeldAndDeliveredIsSuccess) {
  EXPECT_EQ(Classify(Attempt(1, kHeldVerdict, kHeldVerdict, true)), AttemptClass::kSuccess);
  // A lucky grasp: the executed one held although the commanded one would not have.
  EXPECT_EQ(Classify(Attempt(1, kHeldVerdict, "off_axis", true)), AttemptClass::kSuccess);
}

TEST(ExperimentTest, FailureWithAGoodCommandIsPhysical) {
  EXPECT_EQ(Classify(Attempt(1, "angle", kHeldVerdict, std::nullopt)),
            AttemptClass::kPhysicalFailure);
  // Held, but it landed outside the container.
  EXPECT_EQ(Classify(Attempt(1, kHeldVerdict, kHeldVerdict, false)),
            AttemptClass::kPhysicalFailure);
}

TEST(ExperimentTest, FailureWithABadCommandIsInaccurateDetection) {
  EXPECT_EQ(Classify(Attempt(1, "jaws_on_other_log", "jaws_on_other_log", std::nullopt)),
            AttemptClass::kInaccurateDetection);
  EXPECT_EQ(Classify(Attempt(1, kHeldVerdict, "slip", false)), AttemptClass::kInaccurateDetection);
  // Held but the run ended before the release: not a success.
  EXPECT_EQ(Classify(Attempt(1, kHeldVerdict, kHeldVerdict, std::nullopt)),
            AttemptClass::kPhysicalFailure);
}

std::vector<RunRecord> TwoRuns() {
  RunRecord first;
  first.run = 0;
  first.seed = 11;
  first.logs = 3;
  first.attempts = {
      Attempt(1, kHeldVerdict, kHeldVerdict, true), Attempt(2, "angle", "angle", std::nullopt),
      Attempt(3, kHeldVerdict, kHeldVerdict, true), Attempt(4, kHeldVerdict, kHeldVerdict, true)};
  first.end = {"no_grasp", 0};
  RunRecord second;
  second.run = 1;
  second.seed = 12;
  second.logs = 2;
  second.attempts = {Attempt(1, "off_axis", kHeldVerdict, std::nullopt),
                     Attempt(2, kHeldVerdict, kHeldVerdict, true)};
  second.end = {"no_grasp", 1};
  return {first, second};
}

TEST(ExperimentTest, TalliesPerRunAndInTotal) {
  const std::vector<RunRecord> runs = TwoRuns();
  const TableRow first = Tally(runs[0]);
  EXPECT_EQ(first.attempts, 4);
  EXPECT_EQ(first.successes, 3);
  EXPECT_EQ(first.inaccurate_detection, 1);
  EXPECT_EQ(first.physical_failure, 0);
  EXPECT_DOUBLE_EQ(first.success_rate(), 0.75);
  const TableRow total = Tally(runs);
  EXPECT_EQ(total.attempts, 6);
  EXPECT_EQ(total.successes, 4);
  EXPECT_EQ(total.inaccurate_detection, 1);
  EXPECT_EQ(total.physical_failure, 1);
  EXPECT_EQ(total.logs_left, 1);
  EXPECT_EQ(TableRow{}.success_rate(), 0.0);
}

TEST(ExperimentTest, SummaryLineHasTheIssueFormat) {
  EXPECT_EQ(
      SummaryLine(TwoRuns()),
      "crane-sim: runs=2 attempts=6 inaccurate_detection=1 physical_failure=1 success_rate=0.6667 "
      "logs_left=1");
}

TEST(ExperimentTest, ReportHoldsTheTableTheCommandAndTheChart) {
  const testing::TempDir scratch;
  const std::filesystem::path& folder = scratch.path();
  const std::vector<RunRecord> runs = TwoRuns();
  WriteReport(folder, "crane-sim run --runs 2 --seed 11", runs);
  const std::string md = testing::ReadFile(folder / "report.md");
  EXPECT_NE(md.find("crane-sim run --runs 2 --seed 11"), std::string::npos);
  EXPECT_NE(md.find("| **total** | 6 | 1 | 1 | 66.67 | 1 |"), std::string::npos) << md;
  EXPECT_NE(md.find("| 1 | 4 | 1 | 0 | 75.00 | 0 |"), std::string::npos) << md;
  EXPECT_NE(md.find(SummaryLine(runs)), std::string::npos);
  const std::string svg = testing::ReadFile(folder / "outcomes.svg");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  // One dot per attempt, and no temporary file left behind.
  std::size_t dots = 0;
  for (std::size_t at = svg.find("<circle"); at != std::string::npos;
       at = svg.find("<circle", at + 1))
    ++dots;
  EXPECT_EQ(dots, 6u);
  EXPECT_FALSE(std::filesystem::exists(folder / "report.md.tmp"));
}

TEST(ExperimentTest, ReadsWorldEventLines) {
  const auto grasp = ParseWorldEventLine(
      "crane-sim world: world-event kind=grasp t=12.345 attempt=2 log=3 outcome=held ideal=slip "
      "place=- "
      "in_container=0 logs_left=4 detail=\"held 0.12 m off centre\"");
  ASSERT_TRUE(grasp);
  EXPECT_TRUE(grasp->grasp);
  EXPECT_DOUBLE_EQ(grasp->t, 12.345);
  EXPECT_EQ(grasp->attempt, 2);
  EXPECT_EQ(grasp->log, 3);
  EXPECT_EQ(grasp->outcome, "held");
  EXPECT_EQ(grasp->ideal, "slip");
  EXPECT_EQ(grasp->logs_left, 4);
  const auto release = ParseWorldEventLine(
      "world-event kind=release t=20.5 attempt=2 log=3 outcome=held ideal=- place=container "
      "in_container=1 "
      "logs_left=3 detail=\"\"");
  ASSERT_TRUE(release);
  EXPECT_FALSE(release->grasp);
  EXPECT_TRUE(release->in_container);
  EXPECT_FALSE(ParseWorldEventLine("crane-sim world: ready port=1502 domain=7 logs=5"));
  EXPECT_THROW(ParseWorldEventLine("world-event kind=grasp t=1 attempt=1 log=2 outcome=held"),
               std::invalid_argument);
  EXPECT_THROW(
      ParseWorldEventLine("world-event kind=grasp t=soon attempt=1 log=2 outcome=held ideal=held "
                          "in_container=0 logs_left=1"),
      std::invalid_argument);
}

TEST(ExperimentTest, ReadsTheWorldsStopLine) {
  const auto stop = ParseWorldStopLine(
      "crane-sim world: stopped (SIGTERM) t=180.911 frames=90 frame_rate_hz=0.50 logs_left=1");
  ASSERT_TRUE(stop);
  EXPECT_DOUBLE_EQ(stop->t, 180.911);
  EXPECT_EQ(stop->frames, 90u);
  EXPECT_DOUBLE_EQ(stop->frame_rate_hz, 0.5);
  EXPECT_FALSE(ParseWorldStopLine("crane-sim world: ready port=1502 domain=7 logs=5"));
  try {
    ParseWorldStopLine("crane-sim world: stopped (SIGTERM) t=1 frames=2 frame_rate_hz=fast");
    FAIL() << "a rate that is no number was accepted";
  } catch (const std::invalid_argument& error) {
    EXPECT_NE(std::string(error.what()).find("frame_rate_hz"), std::string::npos) << error.what();
  }
  EXPECT_THROW(ParseWorldStopLine("crane-sim world: stopped (SIGTERM) t=1 logs_left=1"),
               std::invalid_argument);
}

TEST(ExperimentTest, ReportSaysWhetherTheCameraKeptItsRate) {
  const testing::TempDir scratch;
  std::vector<RunRecord> runs = TwoRuns();
  for (RunRecord& run : runs) run.camera_hz_asked = 0.5;
  runs[0].camera_hz = 0.49;
  runs[1].camera_hz = 0.31;
  WriteReport(scratch.path(), "crane-sim run", runs);
  std::ifstream in(scratch.path() / "report.md");
  const std::string md((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(
      md.find("0.50 frames per simulated second asked; achieved 0.40 on average, lowest 0.31"),
      std::string::npos)
      << md;
  EXPECT_NE(md.find("camera 0.31 of 0.50 Hz"), std::string::npos) << md;
}

TEST(ExperimentTest, AttemptsPairGraspsWithTheirReleases) {
  std::vector<WorldEventLine> events(4);
  events[0] = {true, 30.0, 1, 2, "held", "held", false, 3};
  events[1] = {false, 45.0, 1, 2, "held", "-", true, 2};
  events[2] = {true, 80.0, 2, 1, "off_axis", "held", false, 2};
  events[3] = {true, 110.0, 3, 1, "held", "held", false, 2};
  const std::vector<AttemptRecord> attempts = AttemptsFromEvents(events);
  ASSERT_EQ(attempts.size(), 3u);
  EXPECT_EQ(Classify(attempts[0]), AttemptClass::kSuccess);
  EXPECT_DOUBLE_EQ(attempts[0].cycle_time_s, 30.0);
  EXPECT_EQ(Classify(attempts[1]), AttemptClass::kPhysicalFailure);
  EXPECT_DOUBLE_EQ(attempts[1].cycle_time_s, 50.0);
  EXPECT_FALSE(attempts[2].delivered);  // the run ended while the log was held
  EXPECT_EQ(attempts[2].attempt, 3);
}

TEST(ExperimentTest, ReportIntoAMissingFolderNamesTheFile) {
  const testing::TempDir scratch;
  const std::filesystem::path folder = scratch / "not-there";
  try {
    WriteReport(folder, "x", TwoRuns());
    FAIL() << "expected an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not-there"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace cranepick::sim
