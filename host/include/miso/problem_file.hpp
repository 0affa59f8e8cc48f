// Problems as JSON (the `miso solve` / `miso predict` input) and solve results as JSON output.
// Input: {"task": T, "problems": [{"state": [NX], "goal": [NX] | "reference": [[NX] x (H+1)],
//          "candidates": [K x H x NU], "warm_start": {"controls": [H x NU], "states": [(H+1) x NX]},
//          "id": uint}]}. Every field is checked; errors name the field (problems[3].state[2] ...). Numbers
//          must be finite and within float32's range (miso computes in float32); ids fit 32 bits.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "miso/solve.hpp"

namespace miso {

struct ProblemFile {
  ProblemBatch<double> problems;       //!< task, B, x0, reference, ids
  int K = 0;                           //!< candidates per problem (1 zero sequence when none are given)
  bool candidates_given = false;
  std::vector<double> candidates;      //!< (B, K, H, NU)
  bool warm_start_given = false;
  std::vector<double> ws_controls;     //!< (B, H, NU) zeros when not given
  std::vector<double> ws_states;       //!< (B, H+1, NX) zeros when not given
};

//! Parses and validates a problems document; `source` names it in error messages.
ProblemFile parse_problem_file(const nlohmann::json& doc, const std::string& source);
//! Reads path (malformed JSON is reported with its byte offset).
ProblemFile read_problem_file(const std::string& path);

//! {"task", "problems": [{"state", "reference", "id"}]} for a batch (what `miso sample-problems` writes).
template <class S>
nlohmann::json problems_to_json(const ProblemBatch<S>& pb);

//! The `miso solve` output document.
template <class S>
nlohmann::json solve_result_to_json(const ProblemBatch<S>& pb, const SolveResult<S>& r, const SolverOptions& o, Mode mode);

//! Reads a JSON file with a clear error for a missing file or malformed text. Strict: a key given
//! twice in one object, or a NUL byte (nlohmann's parser stops there, ignoring what follows), is refused.
nlohmann::json read_json_file(const std::string& path);
//! Writes a JSON document atomically (temp file + rename).
void write_json_file(const std::string& path, const nlohmann::json& doc, int indent = 1);

}  // namespace miso
