#pragma once

#include <istream>
#include <string>

namespace guise {

/// \brief Reads the next line of a committed model's text form that is neither empty nor a
/// '#' comment into \p line; \p line_no counts every line read, for file:line errors.
/// Returns false at the end of \p in. Shared by the parsers of models/*.txt.
inline bool next_model_line(std::istream& in, std::string& line, int& line_no) {
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line[0] != '#') return true;
  }
  return false;
}

}  // namespace guise
