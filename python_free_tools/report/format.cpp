// Formatting helpers of the report (see format.hpp).
#include "report/format.hpp"

#include <cmath>
#include <cstdio>

namespace miso::report {

std::string fmt_fixed(double v, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string fmt_number(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

std::string fmt_time(double ns, double sd_ns) {
  const double a = std::abs(ns);
  const char* unit = "ns";
  double scale = 1;
  if (a >= 1e9) unit = "s", scale = 1e9;
  else if (a >= 1e6) unit = "ms", scale = 1e6;
  else if (a >= 1e3) unit = "µs", scale = 1e3;
  std::string s = fmt_number(ns / scale);
  if (sd_ns >= 0) {  // two significant digits: the spread of a few repetitions is not known better
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.2g", sd_ns / scale);
    s += std::string(" ± ") + buf;
  }
  return s + " " + unit;
}

std::string fmt_rate(double r) {
  const char* prefix[] = {"", "k", "M", "G", "T"};
  int p = 0;
  while (std::abs(r) >= 1000 && p < 4) r /= 1000, ++p;
  return fmt_number(r) + " " + prefix[p] + "/s";
}

std::string context_line(const nlohmann::json& c) {
  std::string s;
  auto add = [&](const std::string& part) { s += (s.empty() ? "" : ", ") + part; };
  auto str = [&](const char* k) { return c.contains(k) && c[k].is_string() ? c[k].get<std::string>() : std::string(); };
  if (!str("cpu").empty()) add(str("cpu"));
  else if (!str("host_name").empty()) add("host " + str("host_name"));
  if (c.contains("num_cpus") && c["num_cpus"].is_number()) add(std::to_string(c["num_cpus"].get<int>()) + " CPUs");
  if (!str("card").empty()) add(str("card"));
  if (!str("omp_num_threads").empty() && str("omp_num_threads") != "unset") add("OMP_NUM_THREADS=" + str("omp_num_threads"));
  if (!str("date").empty()) add(str("date"));
  if (!str("commit").empty()) add("commit " + str("commit"));
  if (!str("uptime").empty()) add("load " + str("uptime"));
  else if (c.contains("load_avg") && c["load_avg"].is_array()) {
    std::string l;
    for (const auto& v : c["load_avg"]) l += (l.empty() ? "" : " ") + fmt_fixed(v.get<double>(), 2);
    add("load " + l);
  }
  if (!str("library_build_type").empty() && str("library_build_type") != "release") add("benchmark library: " + str("library_build_type"));
  return s.empty() ? "no context" : s;
}

std::string cell(const std::string& s) {
  std::string o;
  for (char ch : s) {
    if (ch == '|') o += "\\|";
    else if (ch == '\n') o += ' ';
    else o += ch;
  }
  return o;
}

}  // namespace miso::report
