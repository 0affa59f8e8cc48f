// Ratios and regression flags between two benchmark runs (see compare.hpp).
#include "report/compare.hpp"

#include <cmath>
#include <sstream>

#include "miso/error.hpp"
#include "report/format.hpp"

namespace miso::report {

const char* verdict_name(Verdict v) {
  switch (v) {
    case Verdict::Same: return "same";
    case Verdict::Regression: return "REGRESSION";
    case Verdict::Improvement: return "improvement";
    case Verdict::OnlyOld: return "only in old";
    case Verdict::OnlyNew: return "only in new";
    case Verdict::Error: return "error";
  }
  return "?";
}

std::vector<Comparison> compare(const BenchFile& old_run, const BenchFile& new_run, const CompareOptions& o) {
  MISO_CHECK(o.sigmas > 0 && std::isfinite(o.sigmas), "--sigmas must be positive (got ", o.sigmas, ")");
  MISO_CHECK(o.threshold > 0 && std::isfinite(o.threshold), "--threshold must be positive (got ", o.threshold, ")");
  std::vector<Comparison> out;
  for (const Measurement& a : old_run.runs) {
    Comparison c;
    c.name = a.name;
    c.old_ns = a.time_ns;
    c.old_sd = a.has_spread() ? a.stddev_ns : -1;
    const Measurement* b = new_run.find(a.name);
    if (!b) {
      c.verdict = Verdict::OnlyOld;
    } else if (!a.error.empty() || !b->error.empty() || a.time_ns <= 0 || b->time_ns <= 0) {
      c.new_ns = b->time_ns;
      c.verdict = Verdict::Error;
    } else {
      c.new_ns = b->time_ns;
      c.new_sd = b->has_spread() ? b->stddev_ns : -1;
      c.ratio = c.new_ns / c.old_ns;
      const double diff = c.new_ns - c.old_ns;
      c.by_spread = c.old_sd >= 0 && c.new_sd >= 0;
      const bool changed = c.by_spread ? std::abs(diff) > o.sigmas * std::sqrt(c.old_sd * c.old_sd + c.new_sd * c.new_sd)
                                       : std::abs(c.ratio - 1.0) > o.threshold;
      c.verdict = !changed ? Verdict::Same : diff > 0 ? Verdict::Regression : Verdict::Improvement;
    }
    out.push_back(c);
  }
  for (const Measurement& b : new_run.runs)
    if (!old_run.find(b.name)) {
      Comparison c;
      c.name = b.name;
      c.new_ns = b.time_ns;
      c.verdict = Verdict::OnlyNew;
      out.push_back(c);
    }
  return out;
}

bool any_regression(const std::vector<Comparison>& c) {
  for (const auto& x : c)
    if (x.verdict == Verdict::Regression) return true;
  return false;
}

std::string comparison_markdown(const BenchFile& old_run, const BenchFile& new_run, const std::vector<Comparison>& c,
                                const CompareOptions& o) {
  std::ostringstream md;
  md << "# Benchmark comparison\n\n";
  md << "- old: `" << old_run.path << "` (" << context_line(old_run.context) << ")\n";
  md << "- new: `" << new_run.path << "` (" << context_line(new_run.context) << ")\n\n";
  md << "Ratio = new / old wall time (> 1 is slower). With repetitions on both sides a change counts when it exceeds "
     << o.sigmas << " combined standard deviations; where either side is a single run there is no spread to judge by, "
     << "so a change counts beyond " << fmt_number(100 * o.threshold) << " % (rule column: `1 run`).\n\n";
  int reg = 0, imp = 0;
  for (const auto& x : c) {
    reg += x.verdict == Verdict::Regression;
    imp += x.verdict == Verdict::Improvement;
  }
  md << "**" << reg << " regression" << (reg == 1 ? "" : "s") << ", " << imp << " improvement" << (imp == 1 ? "" : "s")
     << "** out of " << c.size() << " benchmarks.\n\n";
  md << "| benchmark | old | new | ratio | rule | verdict |\n|---|---:|---:|---:|---|---|\n";
  for (const auto& x : c) {
    md << "| `" << x.name << "` | " << (x.verdict == Verdict::OnlyNew ? "" : fmt_time(x.old_ns, x.old_sd)) << " | "
       << (x.verdict == Verdict::OnlyOld ? "" : fmt_time(x.new_ns, x.new_sd)) << " | "
       << (x.ratio > 0 ? fmt_fixed(x.ratio, 3) : "") << " | "
       << (x.ratio > 0 ? (x.by_spread ? std::string("spread") : std::string("1 run")) : std::string()) << " | "
       << verdict_name(x.verdict) << " |\n";
  }
  return md.str();
}

}  // namespace miso::report
