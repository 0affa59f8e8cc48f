// The eval table and argmin heatmap shared by `miso eval` and `miso demo` (defined in commands/eval.cpp).
#pragma once

#include <cstdio>
#include <string>

#include "miso/evaluate.hpp"

namespace miso::tools {

void print_eval_table(const EvalReport& r, std::FILE* out);
void write_argmin_heatmap(const EvalReport& r, const std::string& path);

}  // namespace miso::tools
