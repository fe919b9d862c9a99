#pragma once

/// @file
/// The bookkeeping of the closed-loop experiment (`crane-sim run`), as the paper's Table 3 counts
/// it: every grasp attempt is a success or one failure class, per run and in total, and the report
/// folder that shows them. No processes and no I/O other than the report files live here.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace cranepick::sim {

/// What the world said about one grasp attempt: the grapple closing at a commanded pick.
struct AttemptRecord {
  int run = 0;                ///< run index, from 0
  int attempt = 0;            ///< attempt number within its run, from 1
  int commanded_attempt = 0;  ///< the sequencer's attempt number the world was told (0: none)
  /// The world's verdict on the executed grasp: "held" when a log was held, else the reason
  /// (e.g. "off_axis", "angle", "jaws_on_other_log"; docs/sim.md lists them).
  std::string actual_outcome;
  /// The verdict the commanded grasp would have had with perfect positioning.
  std::string commanded_outcome;
  /// Whether a released log came to rest inside the container; empty when nothing was released
  /// (no log held, or the run ended before the release).
  std::optional<bool> delivered;
  double cycle_time_s = 0.0;  ///< simulated time from the detection request to the next park, s
  std::string overlay;        ///< overlay picture of the detection, relative to the report folder
};

/// The classes of Table 3.
enum class AttemptClass {
  kSuccess,              ///< the log was held and landed in the container
  kInaccurateDetection,  ///< the commanded grasp would have failed even with perfect positioning
  kPhysicalFailure,      ///< the commanded grasp would have succeeded; the executed one failed
};

/// The verdict string of a successful grasp in AttemptRecord.
inline constexpr const char* kHeldVerdict = "held";

/// Classifies one attempt. A held log that is dropped outside the container is a physical
/// failure when the commanded grasp was good, else an inaccurate detection.
AttemptClass Classify(const AttemptRecord& attempt);

/// Why a run ended, as the sequencer reports it.
struct RunEnd {
  std::string reason;  ///< "no_grasp", "attempt_limit", "fault: …", "timeout"
  int logs_left = 0;   ///< logs still in the pile when it ended
};

/// Table 3's row for a set of attempts.
struct TableRow {
  int attempts = 0;
  int inaccurate_detection = 0;
  int physical_failure = 0;
  int successes = 0;
  int logs_left = 0;
  /// successes / attempts; 0 when there were no attempts.
  double success_rate() const;
};

/// One run's attempts and end.
struct RunRecord {
  int run = 0;
  int seed = 0;
  int logs = 0;  ///< logs in the pile at the start
  std::vector<AttemptRecord> attempts;
  RunEnd end;
  double camera_hz_asked = 0.0;  ///< `--frame-rate` of the world, frames per simulated second
  /// Frames per simulated second the world's camera achieved (its stop line); empty when the
  /// world did not say (it died, or an older binary).
  std::optional<double> camera_hz;
};

/// The stop line of `crane-sim world` (`stopped (SIGTERM) t=… frames=… frame_rate_hz=…`).
struct WorldStopLine {
  double t = 0.0;  ///< simulated s
  unsigned long long frames = 0;
  double frame_rate_hz = 0.0;  ///< frames / t
};

/// Parses a line that contains `crane-sim world: stopped`; nullopt for any other line. Throws
/// std::invalid_argument naming the field when the stop line lacks one or has a bad value.
std::optional<WorldStopLine> ParseWorldStopLine(const std::string& line);

/// One `world-event` line of `crane-sim world` (sim/world.h FormatWorldEvent), as read back.
struct WorldEventLine {
  bool grasp = true;  ///< kind=grasp, else kind=release
  double t = 0.0;     ///< simulated s
  int attempt = 0;
  int log = -1;
  std::string outcome;  ///< grasp: the reason name ("held", …)
  std::string ideal;    ///< grasp: the commanded grasp's reason name, "-" when none was told
  bool in_container = false;
  int logs_left = 0;
};

/// Parses a line that contains `world-event kind=…`; nullopt for any other line. Throws
/// std::invalid_argument naming the field when a world-event line lacks one or has a bad value.
std::optional<WorldEventLine> ParseWorldEventLine(const std::string& line);

/// The attempts of one run from its world events, in order: each grasp event starts an attempt
/// (verdicts from its outcome and ideal), the next release event decides `delivered`; the cycle
/// time of an attempt is the simulated time since the previous attempt's grasp (the first's since
/// the start). Run index and overlays are left to the caller.
std::vector<AttemptRecord> AttemptsFromEvents(const std::vector<WorldEventLine>& events);

/// Table 3's row for one run.
TableRow Tally(const RunRecord& run);

/// Table 3's row over all runs (logs_left summed).
TableRow Tally(const std::vector<RunRecord>& runs);

/// The line `crane-sim run` ends with:
/// `crane-sim: runs=N attempts=A inaccurate_detection=I physical_failure=P success_rate=R
/// logs_left=L` with R to four decimals.
std::string SummaryLine(const std::vector<RunRecord>& runs);

/// Writes `report.md` (the command, per-run rows and the total as Table 3, every attempt with its
/// verdicts and overlay) and `outcomes.svg` (outcomes and cycle times per run) into `folder`, which
/// must exist. Each file is written to a temporary name and renamed, so a report is never half
/// written. Throws std::runtime_error naming the file when writing fails.
void WriteReport(const std::filesystem::path& folder, const std::string& command,
                 const std::vector<RunRecord>& runs);

/// The SVG chart of `WriteReport`: per run a stacked bar of attempts by class and the cycle time
/// of each attempt as a dot on a second axis.
std::string OutcomeChartSvg(const std::vector<RunRecord>& runs);

/// The level a daemon's resident set rests at in one run: the least value (kB) its samples hold
/// for at least `hold` samples in a row (at the experiment's 500 ms, 3 is a second and more at
/// rest). A single low sample is a moment between a trim and the next frame's buffers, not a level
/// the daemon holds; nullopt when no value is held that long.
std::optional<long> RestLevelKb(const std::vector<long>& samples_kb, int hold = 3);

/// The median of `values` [begin, end) (the upper one of an even count); 0 when the range is
/// empty.
long UpperMedian(std::vector<long> values, std::size_t begin, std::size_t end);

/// The growth of the rest levels of a run sequence after warm-up: the median level of the last
/// third of `levels` minus the median of the middle third, the first third being the allocator's
/// settling (its layout, and with it the level, moves by megabytes over the first piles). A leak
/// raises every level and shows here in full; a pile that rests higher now and then does not
/// move a median. 0 with fewer than three levels.
long RestGrowthKb(const std::vector<long>& levels);

}  // namespace cranepick::sim
