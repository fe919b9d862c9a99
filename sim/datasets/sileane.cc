#include "sim/datasets/sileane.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <utility>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "sim/datasets/files.h"

namespace cranepick::datasets {

namespace {

bool IsPng(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png";
}

/// dir/<name>.PNG or dir/<name>.png, whichever exists; throws naming the first when neither.
std::filesystem::path FindPng(const std::filesystem::path& dir, const std::string& name) {
  for (const char* ext : {".PNG", ".png"}) {
    std::filesystem::path file = dir / (name + ext);
    if (std::filesystem::is_regular_file(file)) return file;
  }
  throw DatasetFormatError(dir / (name + ".PNG"), 0, "does not exist (nor with .png)");
}

std::vector<double> ParseValues(const std::filesystem::path& file, int line, const std::string& key,
                                const std::vector<std::string_view>& words, std::size_t count) {
  if (words.size() != count + 1) {
    throw DatasetFormatError(file, line,
                             key + " needs " + std::to_string(count) + " number" +
                                 (count == 1 ? "" : "s") + ", got " +
                                 std::to_string(words.size() - 1));
  }
  std::vector<double> values;
  for (std::size_t i = 1; i < words.size(); ++i) {
    const auto value = ParseNumber(words[i]);
    if (!value || !std::isfinite(*value)) {
      throw DatasetFormatError(file, line,
                               key + ": '" + std::string(words[i]) + "' is not a finite number");
    }
    values.push_back(*value);
  }
  return values;
}

[[noreturn]] void FailObject(const std::filesystem::path& file, std::size_t index,
                             const std::string& problem) {
  throw DatasetFormatError(file, 0, "object " + std::to_string(index) + ": " + problem);
}

/// The line (from 1) of a byte offset into `text`.
int LineOfByte(const std::string& text, std::size_t byte) {
  const std::size_t end = std::min(byte, text.size());
  return 1 +
         static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(end), '\n'));
}

}  // namespace

SileaneCamera ReadSileaneCamera(const std::filesystem::path& file) {
  const std::vector<std::string> lines = ReadLines(file);
  std::map<std::string, std::vector<double>> values;
  const std::map<std::string, std::size_t> counts = {
      {"fu", 1},         {"fv", 1},       {"cu", 1},       {"cv", 1},
      {"clip_start", 1}, {"clip_end", 1}, {"location", 3}, {"rotation", 4}};
  for (int i = 0; i < static_cast<int>(lines.size()); ++i) {
    const std::vector<std::string_view> words = SplitWords(lines[i]);
    if (words.empty() || words[0].front() == '#') continue;
    const std::string key(words[0]);
    const auto known = counts.find(key);
    if (known == counts.end()) continue;
    if (values.count(key) != 0) throw DatasetFormatError(file, i + 1, key + " is given twice");
    values[key] = ParseValues(file, i + 1, key, words, known->second);
  }
  for (const auto& [key, count] : counts) {
    if (values.count(key) == 0) throw DatasetFormatError(file, 0, "has no " + key);
  }
  SileaneCamera camera;
  camera.fu = values["fu"][0];
  camera.fv = values["fv"][0];
  camera.cu = values["cu"][0];
  camera.cv = values["cv"][0];
  camera.clip_start = values["clip_start"][0];
  camera.clip_end = values["clip_end"][0];
  const std::vector<double>& p = values["location"];
  camera.location = Eigen::Vector3d(p[0], p[1], p[2]);
  const std::vector<double>& q = values["rotation"];
  camera.rotation = Eigen::Vector4d(q[0], q[1], q[2], q[3]);
  if (!(camera.clip_end > camera.clip_start)) {
    throw DatasetFormatError(file, 0, "clip_end must be greater than clip_start");
  }
  if (!(camera.fu > 0.0 && camera.fv > 0.0)) {
    throw DatasetFormatError(file, 0, "fu and fv must be positive");
  }
  return camera;
}

std::vector<SileaneObject> ReadSileaneObjects(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw DatasetFormatError(file, 0, "cannot be opened for reading");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  nlohmann::json document;
  try {
    document = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    throw DatasetFormatError(file, LineOfByte(text, e.byte == 0 ? 0 : e.byte - 1),
                             "is not valid JSON (" + std::string(e.what()) + ")");
  }
  if (!document.is_array()) throw DatasetFormatError(file, 0, "must hold a list of objects");
  std::vector<SileaneObject> objects;
  for (std::size_t i = 0; i < document.size(); ++i) {
    const nlohmann::json& item = document[i];
    if (!item.is_object()) FailObject(file, i, "is not a JSON object");
    SileaneObject object;
    const auto id = item.find("segmentation_id");
    if (id == item.end() || !id->is_number_integer() || *id < 0 || *id > 65535) {
      FailObject(file, i, "needs an integer segmentation_id in [0, 65535]");
    }
    object.segmentation_id = id->get<int>();
    if (const auto R = item.find("R"); R != item.end()) {
      if (!R->is_array() || R->size() != 3) FailObject(file, i, "R must be a 3x3 list of numbers");
      for (int r = 0; r < 3; ++r) {
        const nlohmann::json& row = (*R)[r];
        if (!row.is_array() || row.size() != 3)
          FailObject(file, i, "R must be a 3x3 list of numbers");
        for (int c = 0; c < 3; ++c) {
          if (!row[c].is_number()) FailObject(file, i, "R must be a 3x3 list of numbers");
          object.R(r, c) = row[c].get<double>();
        }
      }
    }
    if (const auto t = item.find("t"); t != item.end()) {
      if (!t->is_array() || t->size() != 3) FailObject(file, i, "t must be a list of 3 numbers");
      for (int r = 0; r < 3; ++r) {
        if (!(*t)[r].is_number()) FailObject(file, i, "t must be a list of 3 numbers");
        object.t[r] = (*t)[r].get<double>();
      }
    }
    objects.push_back(object);
  }
  return objects;
}

SileaneDataset::SileaneDataset(std::filesystem::path root)
    : root_(std::move(root)), camera_(ReadSileaneCamera(root_ / "camera_params.txt")) {
  const std::filesystem::path depth_dir = root_ / "depth";
  if (!std::filesystem::is_directory(depth_dir)) {
    throw DatasetFormatError(depth_dir, 0, "does not exist");
  }
  for (const auto& entry : std::filesystem::directory_iterator(depth_dir)) {
    if (entry.is_regular_file() && IsPng(entry.path())) {
      names_.push_back(entry.path().stem().string());
    }
  }
  std::sort(names_.begin(), names_.end());
}

std::vector<SileaneObject> SileaneDataset::Objects(std::size_t index) const {
  const std::string& name = names_.at(index);
  return ReadSileaneObjects(root_ / "gt" / (name + ".json"));
}

DatasetSample SileaneDataset::Load(std::size_t index) const {
  const std::string& name = names_.at(index);
  DatasetSample sample;
  sample.name = name;
  const std::filesystem::path depth_file = FindPng(root_ / "depth", name);
  const cv::Mat raw = ReadImage(depth_file, cv::IMREAD_UNCHANGED);
  if (raw.type() != CV_16UC1) {
    throw DatasetFormatError(depth_file, 0, "must be a single-channel 16-bit PNG");
  }
  const double scale = (camera_.clip_end - camera_.clip_start) / 65535.0;
  sample.depth.create(raw.size(), CV_32F);
  for (int v = 0; v < raw.rows; ++v) {
    const auto* in = raw.ptr<std::uint16_t>(v);
    auto* out = sample.depth.ptr<float>(v);
    for (int u = 0; u < raw.cols; ++u) {
      out[u] = in[u] == 65535 ? std::numeric_limits<float>::quiet_NaN()
                              : static_cast<float>(camera_.clip_start + scale * in[u]);
    }
  }
  const std::filesystem::path rgb_file = FindPng(root_ / "rgb", name);
  sample.rgb = ReadImage(rgb_file, cv::IMREAD_COLOR);
  if (sample.rgb.size() != raw.size()) {
    throw DatasetFormatError(rgb_file, 0, "differs in size from " + depth_file.string());
  }
  const std::filesystem::path mask_file = FindPng(root_ / "segmentation", name);
  const cv::Mat mask = ReadImage(mask_file, cv::IMREAD_UNCHANGED);
  if (mask.channels() != 1 || (mask.depth() != CV_8U && mask.depth() != CV_16U)) {
    throw DatasetFormatError(mask_file, 0, "must be a single-channel 8- or 16-bit PNG");
  }
  if (mask.size() != raw.size()) {
    throw DatasetFormatError(mask_file, 0, "differs in size from " + depth_file.string());
  }
  std::vector<std::int32_t> instance_of(65536, 0);
  const std::vector<SileaneObject> objects = Objects(index);
  for (std::size_t i = 0; i < objects.size(); ++i) {
    instance_of[objects[i].segmentation_id] = static_cast<std::int32_t>(i + 1);
  }
  cv::Mat values;
  mask.convertTo(values, CV_32S);
  sample.instances.create(mask.size(), CV_32S);
  for (int v = 0; v < values.rows; ++v) {
    const auto* in = values.ptr<std::int32_t>(v);
    auto* out = sample.instances.ptr<std::int32_t>(v);
    for (int u = 0; u < values.cols; ++u) out[u] = instance_of[in[u]];
  }
  return sample;
}

}  // namespace cranepick::datasets
