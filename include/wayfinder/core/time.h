#pragma once
/// @file Time is int64 nanoseconds; seconds as double only at file boundaries.

#include <cmath>
#include <cstdint>
#include <string>

namespace wayfinder {

/// Nanoseconds since an arbitrary epoch (the dataset's).
using TimeNs = int64_t;

constexpr TimeNs kNsPerSecond = 1'000'000'000;

/// Seconds (as written in dataset files) to nanoseconds, rounded to nearest.
inline TimeNs secondsToNs(double seconds) {
  return static_cast<TimeNs>(std::llround(seconds * 1e9));
}

/// Nanoseconds to seconds.
inline double nsToSeconds(TimeNs t_ns) { return static_cast<double>(t_ns) * 1e-9; }

/// Parses a decimal seconds string ("1341845688.561749") exactly into ns,
/// without going through double. Returns false on malformed text.
bool parseSecondsToNs(const std::string& text, TimeNs* t_ns);

/// Formats ns as seconds with 6 decimals (TUM style).
std::string formatSeconds(TimeNs t_ns, int decimals = 6);

/// CPU time used so far by the calling thread, s: a cost measure that does not grow with the
/// machine's load (unlike wall time).
double threadCpuSeconds();
/// CPU time used so far by the whole process (all threads), s.
double processCpuSeconds();

}  // namespace wayfinder
