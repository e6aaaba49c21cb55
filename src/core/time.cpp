#include <cstdlib>
#include <cstdio>
#include <ctime>
#include <wayfinder/core/time.h>

namespace wayfinder {

bool parseSecondsToNs(const std::string& text, TimeNs* t_ns) {
  // Exact decimal parsing: TUM stamps have 16+ significant digits, more than a double keeps
  // comfortably, so integer and fraction are parsed separately.
  size_t i = 0;
  bool negative = false;
  if (i < text.size() && (text[i] == '-' || text[i] == '+')) negative = text[i++] == '-';
  int64_t whole = 0;
  size_t digits = 0;
  while (i < text.size() && text[i] >= '0' && text[i] <= '9') {
    if (whole > (INT64_MAX / 10 - 9) / kNsPerSecond) return false;
    whole = whole * 10 + (text[i++] - '0');
    ++digits;
  }
  int64_t frac = 0;
  int64_t scale = kNsPerSecond;
  bool round_up = false;
  if (i < text.size() && text[i] == '.') {
    ++i;
    bool first_dropped = true;
    while (i < text.size() && text[i] >= '0' && text[i] <= '9') {
      if (scale > 1) {
        scale /= 10;
        frac += (text[i] - '0') * scale;
      } else if (first_dropped) {
        round_up = text[i] >= '5';
        first_dropped = false;
      }
      ++i;
      ++digits;
    }
  }
  if (digits == 0) return false;
  if (i != text.size()) {
    // Fall back for exponent notation ("1.3e9"); anything else is malformed.
    if (text[i] != 'e' && text[i] != 'E') return false;
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (end != text.c_str() + text.size()) return false;
    *t_ns = secondsToNs(v);
    return true;
  }
  TimeNs v = whole * kNsPerSecond + frac + (round_up ? 1 : 0);
  *t_ns = negative ? -v : v;
  return true;
}

std::string formatSeconds(TimeNs t_ns, int decimals) {
  const bool negative = t_ns < 0;
  const uint64_t a = negative ? static_cast<uint64_t>(-t_ns) : static_cast<uint64_t>(t_ns);
  uint64_t whole = a / kNsPerSecond;
  uint64_t frac = a % kNsPerSecond;
  if (decimals < 0) decimals = 0;
  if (decimals > 9) decimals = 9;
  uint64_t div = 1;
  for (int k = 0; k < 9 - decimals; ++k) div *= 10;
  uint64_t f = (frac + div / 2) / div;
  uint64_t lim = 1;
  for (int k = 0; k < decimals; ++k) lim *= 10;
  if (f >= lim) {
    f -= lim;
    ++whole;
  }
  char buf[64];
  if (decimals == 0)
    std::snprintf(buf, sizeof buf, "%s%llu", negative ? "-" : "",
                  static_cast<unsigned long long>(whole));
  else
    std::snprintf(buf, sizeof buf, "%s%llu.%0*llu", negative ? "-" : "",
                  static_cast<unsigned long long>(whole), decimals,
                  static_cast<unsigned long long>(f));
  return buf;
}

namespace {
double cpuSeconds(clockid_t clock) {
  timespec ts{};
  clock_gettime(clock, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

double threadCpuSeconds() { return cpuSeconds(CLOCK_THREAD_CPUTIME_ID); }
double processCpuSeconds() { return cpuSeconds(CLOCK_PROCESS_CPUTIME_ID); }

}  // namespace wayfinder
