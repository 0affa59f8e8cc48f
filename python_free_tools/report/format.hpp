// Number formatting for the report's Markdown tables: times with their own unit, rates with SI
// prefixes, and a one-line summary of a benchmark file's context (machine, date, commit, load).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace miso::report {

std::string fmt_fixed(double v, int decimals);
//! Four significant digits, no exponent for ordinary magnitudes ("1234", "0.1235", "1.2e-07").
std::string fmt_number(double v);
//! "812.3 µs" or, with a spread (sd >= 0), "812.3 ± 4.1 µs" (sd to 2 digits); the unit is chosen from ns.
std::string fmt_time(double ns, double sd_ns = -1);
//! "1.234 M/s" for a per-second rate.
std::string fmt_rate(double per_second);
//! host, CPUs, date, and the custom keys (cpu, omp_num_threads, commit, uptime) a recorded run adds with
//! --benchmark_context; missing keys are left out.
std::string context_line(const nlohmann::json& context);
//! Text safe inside a Markdown table cell (| escaped).
std::string cell(const std::string& s);

}  // namespace miso::report
