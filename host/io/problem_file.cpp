// Problem and result JSON (miso/problem_file.hpp).
#include "miso/problem_file.hpp"

#include <cfloat>
#include <cmath>

#include "host/io/json_checked.hpp"
#include "miso/atomic_file.hpp"
#include "miso/error.hpp"
#include "miso/task_registry.hpp"

namespace miso {

using nlohmann::json;

namespace {

double number_at(const json& v, const std::string& where) {
  MISO_CHECK(v.is_number(), where, " must be a number (got ", v.type_name(), ")");
  const double d = v.get<double>();
  MISO_CHECK(std::isfinite(d), where, " is not finite");
  // The engine computes in float32: 1e308 became inf there (predict's candidates, solve's costs).
  MISO_CHECK(std::fabs(d) <= FLT_MAX, where, " = ", d, " is outside the float32 range (|x| <= ", FLT_MAX,
             ") that miso computes in");
  return d;
}

// Reads a vector of exactly n numbers.
void read_vector(const json& v, int n, const std::string& where, double* out) {
  MISO_CHECK(v.is_array(), where, " must be an array of ", n, " numbers (got ", v.type_name(), ")");
  MISO_CHECK(static_cast<int>(v.size()) == n, where, " has ", v.size(), " entries, expected ", n);
  for (int i = 0; i < n; ++i) out[i] = number_at(v[i], where + "[" + std::to_string(i) + "]");
}

// Reads rows x cols numbers given as [[...], ...] (a flat list is accepted when cols == 1).
void read_matrix(const json& v, int rows, int cols, const std::string& where, double* out) {
  MISO_CHECK(v.is_array(), where, " must be an array of ", rows, " rows (got ", v.type_name(), ")");
  MISO_CHECK(static_cast<int>(v.size()) == rows, where, " has ", v.size(), " rows, expected ", rows);
  for (int r = 0; r < rows; ++r) {
    const std::string w = where + "[" + std::to_string(r) + "]";
    if (cols == 1 && v[r].is_number()) out[r] = number_at(v[r], w);
    else read_vector(v[r], cols, w, out + r * cols);
  }
}

}  // namespace

ProblemFile parse_problem_file(const json& doc, const std::string& source) {
  MISO_CHECK(doc.is_object(), source, ": the document must be a JSON object with \"task\" and \"problems\"");
  MISO_CHECK(doc.contains("task") && doc["task"].is_string(), source, ": \"task\" (a string) is missing");
  ProblemFile f;
  auto& pb = f.problems;
  pb.task = doc["task"].get<std::string>();
  const TaskShape sh = task_shape(pb.task);
  const int NX = sh.nx, NU = sh.nu, H = sh.horizon;
  MISO_CHECK(doc.contains("problems") && doc["problems"].is_array(), source, ": \"problems\" (an array) is missing");
  const json& ps = doc["problems"];
  MISO_CHECK(!ps.empty(), source, ": \"problems\" is empty");
  pb.B = static_cast<int>(ps.size());
  pb.x0.resize(static_cast<size_t>(pb.B) * NX);
  pb.reference.resize(static_cast<size_t>(pb.B) * (H + 1) * NX);
  pb.ids.resize(pb.B);
  f.ws_controls.assign(static_cast<size_t>(pb.B) * H * NU, 0.0);
  f.ws_states.assign(static_cast<size_t>(pb.B) * (H + 1) * NX, 0.0);
  const bool first_has_cands = ps[0].is_object() && ps[0].contains("candidates");
  f.candidates_given = first_has_cands;
  f.K = first_has_cands && ps[0]["candidates"].is_array() ? static_cast<int>(ps[0]["candidates"].size()) : 1;
  MISO_CHECK(f.K >= 1, source, ": problems[0].candidates is empty");
  f.candidates.assign(static_cast<size_t>(pb.B) * f.K * H * NU, 0.0);

  for (int b = 0; b < pb.B; ++b) {
    const std::string at = source + ": problems[" + std::to_string(b) + "]";
    const json& p = ps[b];
    MISO_CHECK(p.is_object(), at, " must be an object");
    MISO_CHECK(p.contains("state"), at, ".state is missing");
    read_vector(p["state"], NX, at + ".state", pb.x0.data() + b * NX);
    double* ref = pb.reference.data() + static_cast<size_t>(b) * (H + 1) * NX;
    MISO_CHECK(!(p.contains("goal") && p.contains("reference")), at, " has both \"goal\" and \"reference\"; give one");
    if (p.contains("reference")) {
      read_matrix(p["reference"], H + 1, NX, at + ".reference", ref);
    } else if (p.contains("goal")) {
      read_vector(p["goal"], NX, at + ".goal", ref);
      for (int t = 1; t <= H; ++t)
        for (int i = 0; i < NX; ++i) ref[t * NX + i] = ref[i];
    } else {
      const ReferenceFormat rf = find_task(pb.task).traits.reference_format;
      MISO_CHECK(rf == ReferenceFormat::GoalOrNothing, at, " needs \"", rf == ReferenceFormat::Trajectory ? "reference" : "goal",
                 "\" for task ", pb.task);
      for (int i = 0; i < (H + 1) * NX; ++i) ref[i] = 0;  // toy: no goal; reacher: cost uses to_target only
    }
    pb.ids[b] = static_cast<std::uint32_t>(b);
    if (p.contains("id")) {
      MISO_CHECK(p["id"].is_number_unsigned() || (p["id"].is_number_integer() && p["id"].get<long long>() >= 0),
                 at, ".id must be a non-negative integer");
      pb.ids[b] = static_cast<std::uint32_t>(io::json_integer(p["id"], 0, UINT32_MAX, at + ".id"));  // 2^32 + 32 is not 32
    }
    const bool has = p.contains("candidates");
    MISO_CHECK(has == first_has_cands, at, (has ? " has" : " has no"), " \"candidates\" but problems[0]",
               (first_has_cands ? " has" : " has not"), ": give candidates for every problem or for none");
    if (has) {
      const json& c = p["candidates"];
      MISO_CHECK(c.is_array(), at, ".candidates must be an array of K sequences");
      MISO_CHECK(static_cast<int>(c.size()) == f.K, at, ".candidates has ", c.size(), " sequences but problems[0] has ",
                 f.K, ": every problem needs the same K");
      for (int k = 0; k < f.K; ++k)
        read_matrix(c[k], H, NU, at + ".candidates[" + std::to_string(k) + "]",
                    f.candidates.data() + (static_cast<size_t>(b) * f.K + k) * H * NU);
    }
    if (p.contains("warm_start")) {
      const json& w = p["warm_start"];
      MISO_CHECK(w.is_object() && w.contains("controls") && w.contains("states"), at,
                 ".warm_start must be an object with \"controls\" and \"states\"");
      read_matrix(w["controls"], H, NU, at + ".warm_start.controls", f.ws_controls.data() + b * H * NU);
      read_matrix(w["states"], H + 1, NX, at + ".warm_start.states", f.ws_states.data() + b * (H + 1) * NX);
      f.warm_start_given = true;
    }
  }
  return f;
}

json read_json_file(const std::string& path) {
  // Strict: a key twice in one object (nlohmann keeps the last) or bytes after a NUL are refused.
  return io::parse_json_strict(read_file(path), path);
}

ProblemFile read_problem_file(const std::string& path) { return parse_problem_file(read_json_file(path), path); }

void write_json_file(const std::string& path, const json& doc, int indent) {
  write_file_atomic(path, doc.dump(indent) + "\n");
}

namespace {
template <class S>
json rows(const S* a, int rows, int cols) {
  json out = json::array();
  for (int r = 0; r < rows; ++r) {
    json row = json::array();
    for (int c = 0; c < cols; ++c) row.push_back(double(a[r * cols + c]));
    out.push_back(std::move(row));
  }
  return out;
}
}  // namespace

template <class S>
json problems_to_json(const ProblemBatch<S>& pb) {
  const TaskShape sh = task_shape(pb.task);
  json ps = json::array();
  for (int b = 0; b < pb.B; ++b) {
    json p;
    p["state"] = rows(pb.x0.data() + b * sh.nx, 1, sh.nx)[0];
    p["reference"] = rows(pb.reference.data() + static_cast<size_t>(b) * (sh.horizon + 1) * sh.nx, sh.horizon + 1, sh.nx);
    p["id"] = pb.ids.empty() ? static_cast<std::uint32_t>(b) : pb.ids[b];
    ps.push_back(std::move(p));
  }
  return json{{"task", pb.task}, {"problems", ps}};
}

template <class S>
json solve_result_to_json(const ProblemBatch<S>& pb, const SolveResult<S>& r, const SolverOptions& o, Mode mode) {
  const int H = r.H, NX = r.nx, NU = r.nu;
  auto num = [](S v) { return std::isfinite(double(v)) ? json(double(v)) : json(nullptr); };
  json ps = json::array();
  for (int b = 0; b < r.B; ++b) {
    const int s = r.selected[b];
    const size_t i = static_cast<size_t>(b) * r.K + s;
    json p;
    p["selected"] = s;
    p["cost"] = num(r.cost[i]);
    p["controls"] = rows(r.controls.data() + i * H * NU, H, NU);
    p["states"] = rows(r.states.data() + i * (H + 1) * NX, H + 1, NX);
    p["iterations"] = r.iterations[i];
    json cands = json::array();
    for (int k = 0; k < r.K; ++k) {
      const size_t j = static_cast<size_t>(b) * r.K + k;
      cands.push_back({{"cost", num(r.cost[j])},
                       {"initial_cost", num(r.initial_cost[j])},
                       {"iterations", r.iterations[j]},
                       {"diverged", r.diverged[j] != 0},
                       {"controls", rows(r.controls.data() + j * H * NU, H, NU)}});
    }
    p["candidates"] = std::move(cands);
    ps.push_back(std::move(p));
  }
  return json{{"task", pb.task}, {"optimizer", optimizer_name(o.optimizer)}, {"mode", mode_name(mode)},
              {"K", r.K}, {"problems", ps}};
}

template json problems_to_json<float>(const ProblemBatch<float>&);
template json problems_to_json<double>(const ProblemBatch<double>&);
template json solve_result_to_json<float>(const ProblemBatch<float>&, const SolveResult<float>&, const SolverOptions&, Mode);
template json solve_result_to_json<double>(const ProblemBatch<double>&, const SolveResult<double>&, const SolverOptions&, Mode);

}  // namespace miso
