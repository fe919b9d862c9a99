#include "common/config.h"

#include <cmath>
#include <numbers>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/test_support.h"

namespace cranepick {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;

/// The message of the ConfigError that `action` throws.
template <typename Action>
std::string ErrorOf(Action action) {
  try {
    action();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(no ConfigError thrown)";
}

TEST(ConfigNode, ReadsNumbersAndConvertsDegrees) {
  const ConfigNode root =
      ConfigNode::Parse("a: {b: 2.5, angle_deg: 90, n: 3, xs: [1, 2]}", "t.yaml");
  const ConfigNode a = root.Child("a");
  EXPECT_EQ(a.Number("b"), 2.5);
  EXPECT_NEAR(a.Degrees("angle_deg"), std::numbers::pi / 2.0, 1e-15);
  EXPECT_EQ(a.Integer("n", 0, 10), 3);
  EXPECT_EQ(a.Numbers("xs", 2), (std::vector<double>{1.0, 2.0}));
  EXPECT_EQ(a.path(), "a");
}

TEST(ConfigNode, ErrorsNameFileKeyAndProblem) {
  const ConfigNode root =
      ConfigNode::Parse("joints: {boom: {max: abc, neg: -1, big: 11, n: 2.5}}", "crane.yaml");
  const ConfigNode boom = root.Child("joints").Child("boom");
  EXPECT_EQ(ErrorOf([&] { boom.Number("max"); }), "crane.yaml: joints.boom.max: must be a number");
  EXPECT_EQ(ErrorOf([&] { boom.Number("min"); }), "crane.yaml: joints.boom.min: is missing");
  EXPECT_THAT(ErrorOf([&] { boom.Positive("neg"); }),
              AllOf(HasSubstr("joints.boom.neg"), HasSubstr("must be positive"), HasSubstr("-1")));
  EXPECT_THAT(ErrorOf([&] { boom.NumberIn("big", 0, 10); }),
              AllOf(HasSubstr("joints.boom.big"), HasSubstr("[0, 10]"), HasSubstr("11")));
  EXPECT_THAT(ErrorOf([&] { boom.Integer("n", 0, 5); }), HasSubstr("must be an integer"));
  EXPECT_THAT(ErrorOf([&] { boom.Child("max"); }), HasSubstr("must be a mapping"));
  EXPECT_THAT(ErrorOf([&] {
                boom.ExpectOnlyKeys({"max", "neg", "big"});
              }),
              AllOf(HasSubstr("joints.boom.n"), HasSubstr("not a known key")));
}

TEST(ConfigNode, ReadsBooleansSpelledTrueOrFalse) {
  const ConfigNode root =
      ConfigNode::Parse("a: true\nb: false\nc: yes\nd: 1\ne: [true]\nf: 'true'", "f.yaml");
  EXPECT_TRUE(root.Boolean("a"));
  EXPECT_FALSE(root.Boolean("b"));
  for (const char* key : {"c", "d", "e", "f"}) {
    EXPECT_EQ(ErrorOf([&] { root.Boolean(key); }),
              std::string("f.yaml: ") + key + ": must be true or false");
  }
  EXPECT_EQ(ErrorOf([&] { root.Boolean("g"); }), "f.yaml: g: is missing");
}

TEST(ConfigNode, RejectsNonFiniteNumbers) {
  const ConfigNode root = ConfigNode::Parse("x: .nan\ny: .inf", "f.yaml");
  EXPECT_EQ(ErrorOf([&] { root.Number("x"); }), "f.yaml: x: must be finite");
  EXPECT_EQ(ErrorOf([&] { root.Number("y"); }), "f.yaml: y: must be finite");
}

TEST(ConfigNode, FileErrorsNameTheFile) {
  EXPECT_THAT(ErrorOf([] { ConfigNode::LoadFile("/nonexistent/crane.yaml"); }),
              AllOf(HasSubstr("/nonexistent/crane.yaml"), HasSubstr("cannot be opened")));
  const testing::ScratchFile broken("broken.yaml", "a: 1\nb: [1, 2\n");
  EXPECT_THAT(
      ErrorOf([&] { ConfigNode::LoadFile(broken.path()); }),
      AllOf(HasSubstr(broken.path().string()), HasSubstr("not valid YAML"), HasSubstr("line")));
  const testing::ScratchFile list("list.yaml", "- 1\n- 2\n");
  EXPECT_THAT(ErrorOf([&] { ConfigNode::LoadFile(list.path()); }),
              HasSubstr("must be a YAML mapping"));
}

TEST(ConfigNode, AKeyThatIsAListOrAMapIsAConfigErrorNotAYamlOne) {
  // Found by tests/fuzz/config_fuzz.cc: yaml-cpp's bad conversion escaped ExpectOnlyKeys.
  const ConfigNode root = ConfigNode::Parse("a: 1\n? [x, y]\n: 2\n", "odd.yaml");
  try {
    root.ExpectOnlyKeys({"a"});
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("odd.yaml: (a key): is a list or a map, not a name"));
  }
}

}  // namespace
}  // namespace cranepick
