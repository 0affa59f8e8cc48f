// The task registry (miso/task_registry.hpp). Built-ins come first, added on first use (no static
// registrars: the linker drops them from static libraries), then whatever the program registers.
#include "miso/task_registry.hpp"

#include "host/core/named_registry.hpp"
#include "miso/error.hpp"

namespace miso {

std::vector<TaskEntry> builtin_task_entries();  // host/tasks/builtin_tasks.cpp

namespace {

void check_entry(const TaskEntry& e) {
  MISO_CHECK(!e.name.empty(), "register_task: the task name is empty");
  for (char c : e.name)
    MISO_CHECK((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-', "register_task: task name '",
               e.name, "' may only use a-z, 0-9, '_' and '-' (it names files and CLI values)");
  MISO_CHECK(e.shape.nx >= 1 && e.shape.nu >= 1 && e.shape.horizon >= 1, "register_task '", e.name,
             "': sizes must be positive (NX ", e.shape.nx, ", NU ", e.shape.nu, ", H ", e.shape.horizon, ")");
  MISO_CHECK(static_cast<int>(e.is_angle.size()) == e.shape.nx, "register_task '", e.name, "': is_angle has ",
             e.is_angle.size(), " entries, expected NX = ", e.shape.nx);
  MISO_CHECK(static_cast<bool>(e.sample_problem), "register_task '", e.name, "': no problem sampler");
  MISO_CHECK(static_cast<bool>(e.make_plant), "register_task '", e.name, "': no plant factory");
  MISO_CHECK(e.solve_f && e.solve_d && e.rollout_f && e.rollout_d && e.warm_start_f && e.warm_start_d && e.violation_f && e.violation_d && e.loss_f &&
                 e.loss_d,
             "register_task '", e.name, "': a CPU function is missing (use make_task_entry<Task>())");
  MISO_CHECK(e.traits.episode_steps >= 1, "register_task '", e.name, "': episode_steps must be >= 1");
  MISO_CHECK(e.traits.learning_rate > 0, "register_task '", e.name, "': learning_rate must be > 0");
}

host::NamedRegistry<TaskEntry>& registry() {
  static host::NamedRegistry<TaskEntry> r(builtin_task_entries(), check_entry);
  return r;
}

}  // namespace

void register_task(TaskEntry entry) { registry().add(std::move(entry), "register_task: a task"); }

const TaskEntry& find_task(const std::string& name) {
  if (const TaskEntry* e = registry().find(name)) return *e;
  throw Error("unknown task '" + name + "' (registered: " + registry().name_list() + ")");
}

bool has_task(const std::string& name) { return registry().find(name) != nullptr; }

std::vector<std::string> registered_task_names() { return registry().names(); }

std::string registered_task_list() { return registry().name_list(); }

void set_cuda_solve(const std::string& name, TaskSolveFn<float> f, TaskSolveFn<double> d) {
  const bool found = registry().update(name, [&](TaskEntry& e) {
    e.cuda_solve_f = f;
    e.cuda_solve_d = d;
  });
  MISO_CHECK(found, "set_cuda_solve: register task '", name, "' (miso::register_task) before its CUDA solve");
}

}  // namespace miso
