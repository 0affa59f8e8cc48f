// `miso paper-report`: the paper-scale results page (issue #13) from the `miso eval` reports that
// python_free_tools/run_paper_scale_eval.sh writes, with the paper's published tables beside them
// (report/paper_scale.hpp). Every input is read and checked before anything is written; the page and
// its charts are written atomically.
#include <iostream>
#include <memory>

#include "command_registry.hpp"
#include "report/paper_scale.hpp"

namespace {

MISO_COMMAND(
    "paper-report",
    "Write the paper-scale results page (bench/results/paper_scale.md) from the runs of "
    "python_free_tools/run_paper_scale_eval.sh in --dir: per task, setting and mode each method's mean +- SE, its "
    "ratio to the warm start +- SE (paired over the same test instances / episodes), the paper's number and ratio, "
    "whether MISO < ensemble < regression < warm start holds here and in the paper; the cost-vs-K sweeps and the "
    "state-loss ablation. A missing run file is an error naming it unless --allow-missing.",
    [](CLI::App& sub) {
      auto o = std::make_shared<miso::report::paper::Options>();
      sub.add_option("--dir", o->dir, "folder of the runs (<run>.json, <run>.run.json, pictures)")->capture_default_str();
      sub.add_option("--paper-tables", o->paper_tables, "the paper's published tables (default: DIR/paper_tables.json)");
      sub.add_option("--out", o->out, "the page to write (Markdown)")->capture_default_str();
      sub.add_flag("--allow-missing", o->allow_missing, "list missing runs on the page instead of failing");
      return [o]() {
        o->command = "build/bin/miso paper-report --dir " + o->dir + " --out " + o->out +
                     (o->paper_tables.empty() ? "" : " --paper-tables " + o->paper_tables) +
                     (o->allow_missing ? " --allow-missing" : "");
        const auto r = miso::report::paper::build_paper_report(*o);
        miso::report::paper::write_paper_report(r, *o);
        std::cout << "paper report: " << o->out << " (" << r.charts.size() << " charts";
        if (!r.missing.empty()) std::cout << "; " << r.missing.size() << " runs missing";
        std::cout << ")\n";
        return 0;
      };
    });

}  // namespace
