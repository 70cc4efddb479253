#include "tools/qmp/interrupt.hpp"

#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>

namespace qmp::cli {

namespace {

constexpr int kMaxChildren = 4096;  // qmp sweep --jobs' bound
std::atomic<int> g_count{0}, g_first_signal{0};
std::atomic<int64_t> g_last_ns{0};
std::atomic<pid_t> g_children[kMaxChildren];
static_assert(std::atomic<int>::is_always_lock_free && std::atomic<int64_t>::is_always_lock_free &&
              std::atomic<pid_t>::is_always_lock_free);  // used from the handler

int64_t monotonic_ns() {
  timespec t{};
  ::clock_gettime(CLOCK_MONOTONIC, &t);  // async-signal-safe
  return int64_t(t.tv_sec) * 1000000000 + t.tv_nsec;
}

void on_signal(int sig) {
  const int saved_errno = errno;
  for (auto& c : g_children)
    if (const pid_t pid = c.load(); pid > 0) ::kill(pid, sig);
  const int64_t now = monotonic_ns(), last = g_last_ns.exchange(now);
  if (last != 0 && now - last < 1000000000) {  // the same Ctrl-C, through the parent as well
    errno = saved_errno;
    return;
  }
  const int requests = g_count.fetch_add(1) + 1;
  if (requests == 1) g_first_signal.store(sig);
  if (requests >= 3) {  // stuck, or in a hurry: end as the signal would
    ::signal(sig, SIG_DFL);
    ::raise(sig);
  }
  errno = saved_errno;
}

}  // namespace

void install_interrupt_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESTART;
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
}

int interrupt_count() { return g_count.load(); }
int interrupt_signal() { return g_first_signal.load(); }

std::string interrupt_name() {
  switch (interrupt_signal()) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    case 0: return "";
    default: return "signal " + std::to_string(interrupt_signal());
  }
}

rl::TrainHooks::Stop stop_requested() { return rl::TrainHooks::stop_after(interrupt_count()); }

void forward_interrupts_to(pid_t child) {
  for (auto& c : g_children) {
    pid_t empty = 0;
    if (!c.compare_exchange_strong(empty, child)) continue;
    // A signal that came while the child was being started has not reached it.
    if (const int sig = interrupt_signal(); sig != 0) ::kill(child, sig);
    return;
  }
}

void stop_forwarding_to(pid_t child) {
  for (auto& c : g_children) {
    pid_t mine = child;
    if (c.compare_exchange_strong(mine, 0)) return;
  }
}

int interrupted_exit_code() { return 128 + (interrupt_signal() ? interrupt_signal() : SIGINT); }
bool is_interrupted_exit_code(int code) { return code == 128 + SIGINT || code == 128 + SIGTERM; }

}  // namespace qmp::cli
