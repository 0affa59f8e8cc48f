// A registry of entries by name, shared by the task registry and the initializer table. Built-ins are
// added on first use (no static registrars: the linker drops them from static libraries), then what
// the program registers; a deque, so that references handed out stay valid as it grows.
#pragma once

#include <deque>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "miso/error.hpp"

namespace miso::host {

template <class Entry>
class NamedRegistry {
 public:
  using Check = void (*)(const Entry&);

  NamedRegistry(std::vector<Entry> builtins, Check check) : check_(check) {
    for (auto& e : builtins) add(std::move(e), "built-in");
  }

  //! `what` names the caller and the kind in the error, e.g. "register_task: a task".
  void add(Entry e, const char* what) {
    check_(e);
    std::lock_guard<std::mutex> lock(mu_);
    MISO_CHECK(find_locked(e.name) == nullptr, what, " called '", e.name, "' is already registered");
    entries_.push_back(std::move(e));
  }

  const Entry* find(const std::string& name) const {
    std::lock_guard<std::mutex> lock(mu_);
    return find_locked(name);
  }

  //! Runs `f(entry&)` under the lock; false when no entry has that name.
  template <class F>
  bool update(const std::string& name, F&& f) {
    std::lock_guard<std::mutex> lock(mu_);
    Entry* e = const_cast<Entry*>(find_locked(name));
    if (e == nullptr) return false;
    f(*e);
    return true;
  }

  std::vector<std::string> names() const {
    std::lock_guard<std::mutex> lock(mu_);
    std::vector<std::string> v;
    for (const auto& e : entries_) v.push_back(e.name);
    return v;
  }

  //! "a, b, c"
  std::string name_list() const {
    std::string s;
    for (const auto& n : names()) s += (s.empty() ? "" : ", ") + n;
    return s;
  }

 private:
  const Entry* find_locked(const std::string& name) const {
    for (const auto& e : entries_)
      if (e.name == name) return &e;
    return nullptr;
  }

  mutable std::mutex mu_;
  std::deque<Entry> entries_;
  Check check_;
};

}  // namespace miso::host
