// `miso solve`: a batch of problems from a JSON file, solved from their candidates, to JSON.
#include "command_registry.hpp"
#include "miso/error.hpp"
#include "miso/problem_file.hpp"
#include "miso/solve.hpp"
#include "backend_cli.hpp"
#include "solver_cli.hpp"

#include <iostream>

namespace {

struct SolveFlags {
  std::string task, problems, out, mode = "single", backend = "cpu";
  miso::tools::SolverFlags solver;
};

MISO_COMMAND("solve",
             "Solve problems from a JSON file. IN: {\"task\": T, \"problems\": [{\"state\": [NX], \"goal\": [NX] | "
             "\"reference\": [[NX] x (H+1)], \"candidates\": [K x H x NU], \"id\": n}]} (no candidates: one zero "
             "sequence; goal is broadcast to every reference row). OUT: per problem \"selected\", \"cost\", "
             "\"controls\", \"states\", \"iterations\", and per candidate \"cost\", \"initial_cost\", "
             "\"iterations\", \"diverged\", \"controls\".",
             [](CLI::App& sub) {
               auto f = std::make_shared<SolveFlags>();
               sub.add_option("--task", f->task, ::miso::tools::task_option_help() + " (must match the file)")->required();
               sub.add_option("--problems", f->problems, "input problems JSON")->required();
               sub.add_option("--out", f->out, "output JSON (written atomically)")->required();
               sub.add_option("--mode", f->mode, "single: select on initial costs, refine one; multiple: refine all, then select")
                   ->capture_default_str();
               miso::tools::add_backend_flag(sub, f->backend);
               miso::tools::add_solver_flags(sub, f->solver);
               return [f]() {
                 const miso::ProblemFile pf = miso::read_problem_file(f->problems);
                 MISO_CHECK(pf.problems.task == f->task, "--task ", f->task, " does not match the file's task '",
                            pf.problems.task, "'");
                 const miso::SolverOptions o = miso::tools::make_solver_options(f->solver, f->task);
                 const miso::Mode mode = miso::parse_mode(f->mode);
                 miso::ProblemBatch<float> pb;
                 pb.task = pf.problems.task;
                 pb.B = pf.problems.B;
                 pb.x0.assign(pf.problems.x0.begin(), pf.problems.x0.end());
                 pb.reference.assign(pf.problems.reference.begin(), pf.problems.reference.end());
                 pb.ids = pf.problems.ids;
                 const std::vector<float> cands(pf.candidates.begin(), pf.candidates.end());
                 const auto r = miso::solve<float>(pb, cands.data(), pf.K, o, mode, {}, miso::tools::checked_backend(f->backend));
                 miso::write_json_file(f->out, miso::solve_result_to_json(pb, r, o, mode));
                 int diverged = 0;
                 for (auto d : r.diverged) diverged += d;
                 std::cout << "solved " << pb.B << " problems x " << pf.K << " candidates with "
                           << miso::optimizer_name(o.optimizer) << " (" << f->mode << "); " << diverged
                           << " diverged candidates dropped; wrote " << f->out << "\n";
                 return 0;
               };
             });

}  // namespace
