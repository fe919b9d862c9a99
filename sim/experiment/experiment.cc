#include "sim/experiment/experiment.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "common/format.h"

namespace cranepick::sim {
namespace {

const char* ClassName(AttemptClass c) {
  switch (c) {
    case AttemptClass::kSuccess:
      return "success";
    case AttemptClass::kInaccurateDetection:
      return "inaccurate detection";
    case AttemptClass::kPhysicalFailure:
      return "physical failure";
  }
  return "?";
}

void WriteAtomically(const std::filesystem::path& path, const std::string& content) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << content;
    out.flush();
    if (!out) throw std::runtime_error(tmp.string() + ": cannot write the report file");
  }
  std::error_code error;
  std::filesystem::rename(tmp, path, error);
  if (error)
    throw std::runtime_error(path.string() +
                             ": cannot rename the report file into place: " + error.message());
}

/// Whether the world's camera kept its rate in every run: a camera slower than asked gives graspd
/// older frames (the closed loop is then not the one the figures claim).
std::string CameraRateLine(const std::vector<RunRecord>& runs) {
  double lowest = 0.0, sum = 0.0, asked = 0.0;
  int told = 0;
  for (const RunRecord& run : runs) {
    asked = std::max(asked, run.camera_hz_asked);
    if (!run.camera_hz) continue;
    lowest = told == 0 ? *run.camera_hz : std::min(lowest, *run.camera_hz);
    sum += *run.camera_hz;
    ++told;
  }
  if (told == 0) return "Camera: the world reported no frame rate.";
  return "Camera: " + Fixed(asked, 2) + " frames per simulated second asked; achieved " +
         Fixed(sum / told, 2) + " on average, lowest " + Fixed(lowest, 2) + " (" +
         std::to_string(told) + " of " + std::to_string(runs.size()) + " runs reported).";
}

void AppendRow(std::ostringstream& md, const std::string& label, const TableRow& row) {
  md << "| " << label << " | " << row.attempts << " | " << row.inaccurate_detection << " | "
     << row.physical_failure << " | " << Fixed(100.0 * row.success_rate(), 2) << " | "
     << row.logs_left << " |\n";
}

/// The key=value words of one log line; text() and number() throw std::invalid_argument naming
/// the key and the line when a key is missing or its value is not a number.
class LineFields {
 public:
  LineFields(const std::string& fields, std::string line, std::string what)
      : line_(std::move(line)), what_(std::move(what)) {
    std::istringstream in(fields);
    for (std::string item; in >> item;) {
      const std::size_t eq = item.find('=');
      if (eq != std::string::npos) values_[item.substr(0, eq)] = item.substr(eq + 1);
    }
  }

  const std::string& text(const std::string& key) const {
    const auto it = values_.find(key);
    if (it == values_.end()) throw std::invalid_argument(what_ + " without " + key + ": " + line_);
    return it->second;
  }

  double number(const std::string& key) const {
    const std::string& value = text(key);
    std::size_t used = 0;
    double result = 0.0;
    try {
      result = std::stod(value, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != value.size() || value.empty())
      throw std::invalid_argument(what_ + " " + key + " is not a number: " + line_);
    return result;
  }

 private:
  std::map<std::string, std::string> values_;
  std::string line_;
  std::string what_;
};

}  // namespace

std::optional<WorldEventLine> ParseWorldEventLine(const std::string& line) {
  const std::size_t start = line.find("world-event kind=");
  if (start == std::string::npos) return std::nullopt;
  // key=value fields up to detail="…", which may hold spaces and comes last
  std::string fields = line.substr(start + std::string("world-event ").size());
  const std::size_t detail = fields.find(" detail=");
  if (detail != std::string::npos) fields.resize(detail);
  const LineFields values(fields, line, "world-event");
  WorldEventLine event;
  const std::string& kind = values.text("kind");
  if (kind != "grasp" && kind != "release") {
    throw std::invalid_argument("world-event kind must be grasp or release: " + line);
  }
  event.grasp = kind == "grasp";
  event.t = values.number("t");
  event.attempt = static_cast<int>(values.number("attempt"));
  event.log = static_cast<int>(values.number("log"));
  event.outcome = values.text("outcome");
  event.ideal = values.text("ideal");
  event.in_container = values.number("in_container") != 0.0;
  event.logs_left = static_cast<int>(values.number("logs_left"));
  return event;
}

std::optional<WorldStopLine> ParseWorldStopLine(const std::string& line) {
  const std::size_t start = line.find("crane-sim world: stopped");
  if (start == std::string::npos) return std::nullopt;
  const LineFields values(line.substr(start), line, "world stop line");
  WorldStopLine stop;
  stop.t = values.number("t");
  const double frames = values.number("frames");
  if (frames < 0.0) throw std::invalid_argument("world stop line frames is negative: " + line);
  stop.frames = static_cast<unsigned long long>(frames);
  stop.frame_rate_hz = values.number("frame_rate_hz");
  return stop;
}

std::vector<AttemptRecord> AttemptsFromEvents(const std::vector<WorldEventLine>& events) {
  std::vector<AttemptRecord> attempts;
  double previous_grasp_t = 0.0;
  for (const WorldEventLine& event : events) {
    if (event.grasp) {
      AttemptRecord a;
      a.attempt = static_cast<int>(attempts.size()) + 1;
      a.commanded_attempt = event.attempt;
      a.actual_outcome = event.outcome;
      a.commanded_outcome = event.ideal;
      a.cycle_time_s = event.t - previous_grasp_t;
      previous_grasp_t = event.t;
      attempts.push_back(a);
    } else if (!attempts.empty() && !attempts.back().delivered &&
               attempts.back().actual_outcome == kHeldVerdict) {
      attempts.back().delivered = event.in_container;
    }
  }
  return attempts;
}

AttemptClass Classify(const AttemptRecord& attempt) {
  const bool delivered =
      attempt.actual_outcome == kHeldVerdict && attempt.delivered.value_or(false);
  if (delivered) return AttemptClass::kSuccess;
  return attempt.commanded_outcome == kHeldVerdict ? AttemptClass::kPhysicalFailure
                                                   : AttemptClass::kInaccurateDetection;
}

double TableRow::success_rate() const {
  return attempts == 0 ? 0.0 : static_cast<double>(successes) / attempts;
}

TableRow Tally(const RunRecord& run) {
  TableRow row;
  for (const AttemptRecord& attempt : run.attempts) {
    ++row.attempts;
    switch (Classify(attempt)) {
      case AttemptClass::kSuccess:
        ++row.successes;
        break;
      case AttemptClass::kInaccurateDetection:
        ++row.inaccurate_detection;
        break;
      case AttemptClass::kPhysicalFailure:
        ++row.physical_failure;
        break;
    }
  }
  row.logs_left = run.end.logs_left;
  return row;
}

TableRow Tally(const std::vector<RunRecord>& runs) {
  TableRow total;
  for (const RunRecord& run : runs) {
    const TableRow row = Tally(run);
    total.attempts += row.attempts;
    total.inaccurate_detection += row.inaccurate_detection;
    total.physical_failure += row.physical_failure;
    total.successes += row.successes;
    total.logs_left += row.logs_left;
  }
  return total;
}

std::string SummaryLine(const std::vector<RunRecord>& runs) {
  const TableRow total = Tally(runs);
  return "crane-sim: runs=" + std::to_string(runs.size()) +
         " attempts=" + std::to_string(total.attempts) +
         " inaccurate_detection=" + std::to_string(total.inaccurate_detection) +
         " physical_failure=" + std::to_string(total.physical_failure) +
         " success_rate=" + Fixed(total.success_rate(), 4) +
         " logs_left=" + std::to_string(total.logs_left);
}

std::string OutcomeChartSvg(const std::vector<RunRecord>& runs) {
  constexpr double kWidth = 760, kHeight = 380, kLeft = 60, kRight = 70, kTop = 40, kBottom = 50;
  const double plot_w = kWidth - kLeft - kRight, plot_h = kHeight - kTop - kBottom;
  int max_attempts = 1;
  double max_cycle = 1.0;
  for (const RunRecord& run : runs) {
    max_attempts = std::max(max_attempts, static_cast<int>(run.attempts.size()));
    for (const AttemptRecord& a : run.attempts) max_cycle = std::max(max_cycle, a.cycle_time_s);
  }
  max_cycle = std::ceil(max_cycle / 10.0) * 10.0;
  const double slot = plot_w / static_cast<double>(std::max<std::size_t>(runs.size(), 1));
  const double bar = slot * 0.6;
  const auto y_count = [&](double n) { return kTop + plot_h * (1.0 - n / max_attempts); };
  const auto y_time = [&](double t) { return kTop + plot_h * (1.0 - t / max_cycle); };
  const char* colours[] = {"#3a9d3a", "#e08a1e", "#c0392b"};

  std::ostringstream svg;
  svg << R"(<svg xmlns="http://www.w3.org/2000/svg" width=")" << kWidth << R"(" height=")"
      << kHeight << R"(" font-family="sans-serif" font-size="12">)"
      << "\n"
      << R"(<rect width="100%" height="100%" fill="white"/>)"
      << "\n"
      << R"(<text x=")" << kLeft
      << R"(" y="20" font-size="14">Grasp attempts per run by outcome (bars) and cycle time per attempt (dots)</text>)"
      << "\n";
  // Axes with ticks: attempts on the left, cycle time on the right.
  svg << R"(<line x1=")" << kLeft << R"(" y1=")" << kTop << R"(" x2=")" << kLeft << R"(" y2=")"
      << kTop + plot_h << R"(" stroke="black"/>)"
      << "\n";
  svg << R"(<line x1=")" << kLeft + plot_w << R"(" y1=")" << kTop << R"(" x2=")" << kLeft + plot_w
      << R"(" y2=")" << kTop + plot_h << R"(" stroke="black"/>)"
      << "\n";
  svg << R"(<line x1=")" << kLeft << R"(" y1=")" << kTop + plot_h << R"(" x2=")" << kLeft + plot_w
      << R"(" y2=")" << kTop + plot_h << R"(" stroke="black"/>)"
      << "\n";
  for (int n = 0; n <= max_attempts; ++n) {
    svg << R"(<text x=")" << kLeft - 8 << R"(" y=")" << y_count(n) + 4 << R"(" text-anchor="end">)"
        << n << "</text>\n";
  }
  for (int k = 0; k <= 4; ++k) {
    const double t = max_cycle * k / 4.0;
    svg << R"(<text x=")" << kLeft + plot_w + 8 << R"(" y=")" << y_time(t) + 4 << R"(">)"
        << Fixed(t, 0) << "</text>\n";
  }
  svg << R"(<text x="16" y=")" << kTop + plot_h / 2 << "\" transform=\"rotate(-90 16 "
      << kTop + plot_h / 2 << "\" text-anchor=\"middle\">attempts</text>"
      << "\n";
  svg << R"(<text x=")" << kWidth - 14 << R"(" y=")" << kTop + plot_h / 2
      << "\" transform=\"rotate(90 " << kWidth - 14 << " " << kTop + plot_h / 2
      << "\" text-anchor=\"middle\">cycle time (s, simulated)</text>"
      << "\n";
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const RunRecord& run = runs[i];
    const double x = kLeft + slot * (static_cast<double>(i) + 0.2);
    int stacked = 0;
    for (const AttemptClass c : {AttemptClass::kSuccess, AttemptClass::kInaccurateDetection,
                                 AttemptClass::kPhysicalFailure}) {
      const auto n = std::count_if(run.attempts.begin(), run.attempts.end(),
                                   [c](const AttemptRecord& a) { return Classify(a) == c; });
      if (n == 0) continue;
      svg << R"(<rect x=")" << x << R"(" y=")" << y_count(stacked + static_cast<double>(n))
          << R"(" width=")" << bar << R"(" height=")"
          << y_count(stacked) - y_count(stacked + static_cast<double>(n)) << R"(" fill=")"
          << colours[static_cast<int>(c)] << R"("/>)"
          << "\n";
      stacked += static_cast<int>(n);
    }
    for (std::size_t k = 0; k < run.attempts.size(); ++k) {
      const double cx =
          x + bar * (static_cast<double>(k) + 0.5) / static_cast<double>(run.attempts.size());
      svg << R"(<circle cx=")" << cx << R"(" cy=")" << y_time(run.attempts[k].cycle_time_s)
          << R"(" r="3" fill="black"/>)"
          << "\n";
    }
    svg << R"(<text x=")" << x + bar / 2 << R"(" y=")" << kTop + plot_h + 16
        << R"(" text-anchor="middle">)" << run.run + 1 << "</text>\n";
  }
  svg << R"(<text x=")" << kLeft + plot_w / 2 << R"(" y=")" << kHeight - 8
      << R"(" text-anchor="middle">run</text>)"
      << "\n";
  for (int c = 0; c < 3; ++c) {
    const double lx = kLeft + 10 + 170.0 * c;
    svg << R"(<rect x=")" << lx << R"(" y="28" width="10" height="10" fill=")" << colours[c]
        << R"("/>)"
        << R"(<text x=")" << lx + 14 << R"(" y="37">)" << ClassName(static_cast<AttemptClass>(c))
        << "</text>\n";
  }
  svg << "</svg>\n";
  return svg.str();
}

void WriteReport(const std::filesystem::path& folder, const std::string& command,
                 const std::vector<RunRecord>& runs) {
  std::ostringstream md;
  md << "# crane-sim run: closed-loop picking experiment\n\n"
     << "Command:\n\n```\n"
     << command << "\n```\n\n"
     << "## Table 3 (the paper's grasp evaluation)\n\n"
     << "| run | attempts | inaccurate grasp detection | physical failure | grasp success rate (%) "
        "| logs left |\n"
     << "|---|---|---|---|---|---|\n";
  for (const RunRecord& run : runs) AppendRow(md, std::to_string(run.run + 1), Tally(run));
  AppendRow(md, "**total**", Tally(runs));
  md << "\nThe paper (12 runs, up to 7 logs): 58 attempts, 2 inaccurate detections, 1 physical "
        "failure, 94.82 %.\n\n"
     << SummaryLine(runs) << "\n\n"
     << CameraRateLine(runs) << "\n\n"
     << "![outcomes and cycle times per run](outcomes.svg)\n\n"
     << "## Runs\n\n";
  for (const RunRecord& run : runs) {
    md << "### Run " << run.run + 1 << " (seed " << run.seed << ", " << run.logs << " logs): ended "
       << run.end.reason << ", " << run.end.logs_left << " left, camera "
       << (run.camera_hz ? Fixed(*run.camera_hz, 2) : std::string("?")) << " of "
       << Fixed(run.camera_hz_asked, 2) << " Hz\n\n"
       << "| attempt | class | executed grasp | commanded grasp | delivered | cycle time (s) | "
          "overlay |\n"
       << "|---|---|---|---|---|---|---|\n";
    for (const AttemptRecord& a : run.attempts) {
      md << "| " << a.attempt << " | " << ClassName(Classify(a)) << " | " << a.actual_outcome
         << " | " << a.commanded_outcome << " | "
         << (a.delivered ? (*a.delivered ? "yes" : "no") : "—") << " | " << Fixed(a.cycle_time_s, 1)
         << " | " << (a.overlay.empty() ? "—" : "![](" + a.overlay + ")") << " |\n";
    }
    md << "\n";
  }
  WriteAtomically(folder / "outcomes.svg", OutcomeChartSvg(runs));
  WriteAtomically(folder / "report.md", md.str());
}

std::optional<long> RestLevelKb(const std::vector<long>& samples_kb, int hold) {
  std::optional<long> level;
  int streak = 0;
  for (std::size_t i = 0; i < samples_kb.size(); ++i) {
    streak = (i > 0 && samples_kb[i] == samples_kb[i - 1]) ? streak + 1 : 1;
    if (streak == hold) level = std::min(level.value_or(samples_kb[i]), samples_kb[i]);
  }
  return level;
}

long UpperMedian(std::vector<long> values, std::size_t begin, std::size_t end) {
  if (begin >= end) return 0;
  const auto first = values.begin() + static_cast<std::ptrdiff_t>(begin);
  const auto last = values.begin() + static_cast<std::ptrdiff_t>(end);
  const auto middle = first + static_cast<std::ptrdiff_t>((end - begin) / 2);
  std::nth_element(first, middle, last);
  return *middle;
}

long RestGrowthKb(const std::vector<long>& levels) {
  const std::size_t third = levels.size() / 3;
  if (third == 0) return 0;
  return UpperMedian(levels, levels.size() - third, levels.size()) -
         UpperMedian(levels, third, 2 * third);
}

}  // namespace cranepick::sim
