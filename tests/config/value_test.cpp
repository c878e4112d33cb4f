#include "config/value.hpp"

#include <sys/stat.h>

#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace guise::config {
namespace {

using ::testing::HasSubstr;

std::string size_error(std::string_view text) {
  auto r = parse_size(text);
  EXPECT_FALSE(r.ok()) << text << " parsed";
  if (r.ok()) return {};
  EXPECT_EQ(r.error().code, Errc::kInvalidArgument) << text;
  return r.error().message;
}

TEST(ParseSize, ReadsWidthAndHeight) {
  EXPECT_EQ(*parse_size("1280x720"), (Size{1280, 720}));
  EXPECT_EQ(*parse_size("16x16"), (Size{16, 16}));
  EXPECT_EQ(*parse_size("7680x4320"), (Size{7680, 4320}));
}

TEST(ParseSize, HugeNumbersAreAnErrorNotACrash) {
  // std::stoi threw std::out_of_range here and guised aborted.
  EXPECT_THAT(size_error("99999999999x1"), HasSubstr("width 99999999999 is out of range"));
  EXPECT_THAT(size_error("1280x99999999999999999999999"), HasSubstr("height"));
  EXPECT_THAT(size_error("99999999999999999999999x720"), HasSubstr("out of range"));
}

TEST(ParseSize, LimitsAndEvennessAreEnforcedAndStated) {
  const std::string rule = "an even width from 16 to 7680 and an even height from 16 to 4320";
  EXPECT_THAT(size_error("7682x720"), HasSubstr(rule));
  EXPECT_THAT(size_error("1280x4322"), HasSubstr("height 4322 is out of range"));
  EXPECT_THAT(size_error("14x720"), HasSubstr("width 14 is out of range"));
  EXPECT_THAT(size_error("321x240"), HasSubstr("width 321 is odd"));
  EXPECT_THAT(size_error("320x241"), HasSubstr("height 241 is odd"));
  EXPECT_THAT(size_error("0x0"), HasSubstr(rule));
}

TEST(ParseSize, OnlyDigitsAndOneX) {
  for (const char* bad : {"big", "", "x", "1280x", "x720", "1280 x720", " 1280x720", "1280x720 ",
                          "-1280x720", "+1280x720", "1280X720", "1280x720x2", "0x500x500",
                          "1280.0x720", "1280*720"}) {
    EXPECT_THAT(size_error(bad), HasSubstr("write WIDTHxHEIGHT")) << bad;
  }
}

TEST(ParseNumber, ReadsDecimalNumbers) {
  EXPECT_DOUBLE_EQ(*parse_number("0.5"), 0.5);
  EXPECT_DOUBLE_EQ(*parse_number("-2"), -2.0);
  EXPECT_DOUBLE_EQ(*parse_number("1e-3"), 1e-3);
  EXPECT_DOUBLE_EQ(*parse_number("1e308"), 1e308);  // a number; ranges are the caller's rule
}

TEST(ParseNumber, SpacesOnEitherSideAreRefusedAlike) {
  // strtod() skipped leading space, so " 0.5" passed and "0.5 " did not.
  for (const char* bad : {" 0.5", "0.5 ", "\t0.5", "0.5\n", " "}) {
    auto r = parse_number(bad);
    ASSERT_FALSE(r.ok()) << '"' << bad << '"';
    EXPECT_THAT(r.error().message, HasSubstr("spaces")) << '"' << bad << '"';
  }
  EXPECT_THAT(parse_number("").error().message, HasSubstr("is empty"));
}

TEST(ParseNumber, NonFiniteAndOverflowingValuesAreRefused) {
  EXPECT_THAT(parse_number("1e999").error().message, HasSubstr("outside the range"));
  EXPECT_THAT(parse_number("-1e999").error().message, HasSubstr("outside the range"));
  for (const char* bad : {"nan", "NaN", "inf", "-inf", "infinity"}) {
    ASSERT_FALSE(parse_number(bad).ok()) << bad;
    EXPECT_THAT(parse_number(bad).error().message, HasSubstr("not a finite number")) << bad;
  }
}

TEST(ParseNumber, OtherFormsAreRefused) {
  for (const char* bad : {"+0.5", "0x10", "0.5Hz", "1,5", "abc", "--1", "1e"}) {
    ASSERT_FALSE(parse_number(bad).ok()) << bad;
    EXPECT_THAT(parse_number(bad).error().message, HasSubstr("is not a number")) << bad;
  }
}

TEST(ParseInteger, StrictDecimal) {
  EXPECT_EQ(*parse_integer("0"), 0);
  EXPECT_EQ(*parse_integer("120"), 120);
  EXPECT_EQ(*parse_integer("-1"), -1);  // a sign is read; ranges are the caller's rule
  EXPECT_EQ(*parse_integer("010"), 10);  // decimal, not octal
  for (const char* bad : {"0x10", "+1", " 1", "1 ", "1.0", "1e3", "", "-"}) {
    EXPECT_FALSE(parse_integer(bad).ok()) << bad;
  }
  EXPECT_THAT(parse_integer("18446744073709551615").error().message, HasSubstr("too large"));
}

TEST(FileType, NamesEachKind) {
  EXPECT_EQ(file_type_text(S_IFREG), "a regular file");
  EXPECT_EQ(file_type_text(S_IFDIR), "a folder");
  EXPECT_EQ(file_type_text(S_IFIFO), "a fifo");
  EXPECT_EQ(file_type_text(S_IFCHR), "a character device");
}

}  // namespace
}  // namespace guise::config
