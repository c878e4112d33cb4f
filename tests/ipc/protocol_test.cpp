#include "ipc/protocol.hpp"

#include <algorithm>

#include <gtest/gtest.h>

namespace guise::ipc {
namespace {

TEST(Protocol, ParsesARequest) {
  auto r = parse_request(R"({"id": 7, "cmd": "avatar.use", "args": ["robot"]})");
  ASSERT_TRUE(std::holds_alternative<Request>(r));
  const auto& req = std::get<Request>(r);
  EXPECT_EQ(req.id, 7);
  EXPECT_EQ(req.cmd, "avatar.use");
  EXPECT_EQ(req.args, std::vector<std::string>{"robot"});
  EXPECT_FALSE(check_request(req).has_value());
}

TEST(Protocol, MalformedInputGivesCodedErrors) {
  struct Case {
    std::string line;
    Code code;
  };
  const Case cases[] = {
      {"hello", Code::kBadRequest},
      {"[1,2]", Code::kBadRequest},
      {R"({"cmd": 5})", Code::kBadRequest},
      {R"({"id": "x", "cmd": "status"})", Code::kBadRequest},
      {R"({"cmd": "status", "args": [1]})", Code::kBadRequest},
      {R"({"cmd": "status", "extra": 1})", Code::kBadRequest},
      {R"({"id": 1})", Code::kBadRequest},
      {std::string("\xff\xfe\x00garbage", 10), Code::kBadRequest},
      {std::string(kMaxRequestBytes + 1, 'x'), Code::kTooLarge},
  };
  for (const auto& c : cases) {
    auto r = parse_request(c.line);
    ASSERT_TRUE(std::holds_alternative<ProtocolError>(r)) << c.line.substr(0, 40);
    EXPECT_EQ(std::get<ProtocolError>(r).code, c.code) << c.line.substr(0, 40);
  }
}

TEST(Protocol, IdsAreEchoedExactlyOrRefused) {
  // The whole int64 range is echoed as sent.
  for (const char* id : {"9223372036854775807", "-9223372036854775808", "0"}) {
    auto r = parse_request(std::string(R"({"id": )") + id + R"(, "cmd": "status"})");
    ASSERT_TRUE(std::holds_alternative<Request>(r)) << id;
    const std::string reply = result_line(std::get<Request>(r).id, {});
    EXPECT_NE(reply.find(std::string("\"id\":") + id + ","), std::string::npos) << reply;
  }
  // Beyond it the id is refused, not wrapped (2^64-1 used to come back as -1).
  for (const char* id : {"18446744073709551615", "9223372036854775808", "18446744073709551616"}) {
    auto r = parse_request(std::string(R"({"id": )") + id + R"(, "cmd": "status"})");
    ASSERT_TRUE(std::holds_alternative<ProtocolError>(r)) << id;
    EXPECT_EQ(std::get<ProtocolError>(r).code, Code::kBadRequest);
    EXPECT_NE(std::get<ProtocolError>(r).message.find("9223372036854775807"), std::string::npos)
        << std::get<ProtocolError>(r).message;
  }
}

TEST(Protocol, CommandTableIsSortedAndChecksArgumentCounts) {
  const auto& t = command_table();
  EXPECT_TRUE(std::is_sorted(t.begin(), t.end(),
                             [](const CommandSpec& a, const CommandSpec& b) { return a.name < b.name; }));
  for (const auto& c : t) EXPECT_EQ(find_command(c.name), &c);
  EXPECT_EQ(find_command("nope"), nullptr);
  Request bad{1, "avatar.use", {}};
  auto err = check_request(bad);
  ASSERT_TRUE(err.has_value());
  EXPECT_EQ(err->code, Code::kBadArguments);
  EXPECT_NE(err->message.find("usage: avatar.use NAME"), std::string::npos);
  Request unknown{1, "format-disk", {}};
  EXPECT_EQ(check_request(unknown)->code, Code::kUnknownCommand);
}

TEST(Protocol, RepliesAreOneJsonLineEach) {
  const std::string ok = result_line(3, {{"x", 1}});
  EXPECT_EQ(ok, "{\"id\":3,\"ok\":true,\"result\":{\"x\":1}}\n");
  const std::string err = error_line(std::nullopt, Code::kNotFound, "bad \xff byte");
  EXPECT_EQ(err.back(), '\n');
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1);
  auto parsed = nlohmann::json::parse(err);
  EXPECT_EQ(parsed["error"]["code"], "not-found");
  EXPECT_TRUE(parsed["id"].is_null());
  auto greet = nlohmann::json::parse(greeting_line("1.2.3"));
  EXPECT_EQ(greet["protocol"], kProtocolVersion);
}

TEST(Protocol, ErrorCodesAreMappedInOnePlace) {
  EXPECT_EQ(code_for(Errc::kNotFound), Code::kNotFound);
  EXPECT_EQ(code_for(Errc::kInvalidArgument), Code::kInvalidValue);
  EXPECT_EQ(code_for(Errc::kIo), Code::kFailed);
  EXPECT_STREQ(to_string(Code::kTooLarge), "too-large");
}

}  // namespace
}  // namespace guise::ipc
