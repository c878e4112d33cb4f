#include "support/data.hpp"

#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace guise::test {

namespace {
std::filesystem::path env_path(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return (v && *v) ? std::filesystem::path(v) : std::filesystem::path(fallback);
}
}  // namespace

std::filesystem::path data_path(std::string_view name) {
  std::filesystem::path cache;
  if (const char* c = std::getenv("GUISE_CACHE"); c && *c) {
    cache = c;
  } else {
    cache = env_path("HOME", "/root") / ".cache/guise";
  }
  auto p = cache / "data" / name;
  if (!std::filesystem::exists(p)) {
    ADD_FAILURE() << "test data " << p << " is missing: run scripts/fetch-data";
  }
  return p;
}

#ifndef GUISE_TEST_SOURCE_DIR
#define GUISE_TEST_SOURCE_DIR "."
#endif
#ifndef GUISE_TEST_BUILD_DIR
#define GUISE_TEST_BUILD_DIR "."
#endif
std::filesystem::path source_dir() { return env_path("GUISE_SOURCE_DIR", GUISE_TEST_SOURCE_DIR); }
std::filesystem::path build_dir() { return env_path("GUISE_BUILD_DIR", GUISE_TEST_BUILD_DIR); }

std::string committed_model(std::string_view name) {
  std::ifstream in(source_dir() / "models" / std::string(name), std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::filesystem::path temp_dir(std::string_view tag) {
  std::string tmpl = (std::filesystem::temp_directory_path() /
                      ("guise-test-" + std::string(tag) + "-XXXXXX")).string();
  if (mkdtemp(tmpl.data()) == nullptr) ADD_FAILURE() << "mkdtemp failed for " << tmpl;
  return tmpl;
}

}  // namespace guise::test
