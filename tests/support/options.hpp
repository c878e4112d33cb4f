#pragma once
// Checks of an *Options struct's validate(): its defaults pass, and one spoiled field is
// refused with an invalid-argument error that names the field.

#include <string>
#include <string_view>

#include <gtest/gtest.h>

#include "core/result.hpp"

namespace guise::test {

/// \brief Spoils a copy of \p options with \p spoil and expects validate() to refuse it,
/// naming \p field.
template <typename Options, typename Spoil>
void expect_refused(Options options, Spoil spoil, std::string_view field) {
  spoil(options);
  const Result<void> r = options.validate();
  ASSERT_FALSE(r.ok()) << field << " was accepted";
  EXPECT_EQ(r.error().code, Errc::kInvalidArgument) << r.error().message;
  EXPECT_NE(r.error().message.find(field), std::string::npos)
      << "the message does not name " << field << ": " << r.error().message;
}

}  // namespace guise::test
