// Internal helpers of the sensor readers/writers: whole-file reads, line
// splitting with line numbers, strict number parsing and file writing. Not
// part of the public API (io.h is).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "nerfvins/sdk/status.h"

namespace nerfvins::sensor_internal {

/// Reads a whole file. NotFound (naming the path) when it does not exist,
/// InvalidArgument when it is a directory, Unavailable when it cannot be read.
Result<std::string> ReadFileText(const std::string& path);

/// One logical line of a text file: 1-based line number, text without the
/// trailing "\r\n" / "\n" and with surrounding blanks trimmed.
struct TextLine {
  int number = 0;
  std::string text;
};

/// Splits text into lines (LF or CRLF). Blank lines are dropped.
std::vector<TextLine> SplitLines(const std::string& text);

/// Trims spaces, tabs and '\r' at both ends.
std::string Trim(const std::string& s);

/// Splits on `sep`, trimming blanks around every field.
std::vector<std::string> SplitFields(const std::string& line, char sep);
/// Splits on runs of spaces / tabs.
std::vector<std::string> SplitWhitespace(const std::string& line);

/// Strict parses: the whole field must be the number (no trailing text).
bool ParseInt64(const std::string& field, int64_t* out);
bool ParseDouble(const std::string& field, double* out);  // accepts nan/inf (checked by callers)

/// "<file>:<line>: <what>" (line omitted when <= 0).
std::string Where(const std::string& file, int line);

/// Writes text to path, creating missing parent folders. Errors name the path.
Status WriteFileText(const std::string& path, const std::string& text);

/// printf-style formatting into a std::string.
std::string Format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

}  // namespace nerfvins::sensor_internal
