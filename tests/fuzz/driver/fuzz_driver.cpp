// A deterministic, mutation-based fuzz driver for text parsers (see docs/RELIABILITY.md).
//
//   qmp_fuzz_<target> --corpus DIR [--corpus DIR ...] [--dict FILE ...] [--runs N] [--seed S]
//                     [--max-len BYTES] [--timeout SECONDS] [--crash-dir DIR] [--seconds T]
//                     [--allow-multiline-errors]
//   qmp_fuzz_<target> FILE...        runs each file once (reproduces a saved crash)
//
// Every corpus file runs once as it is, then N mutants. A mutant is 1-4 mutations of a pool
// entry: byte flips and random bytes, inserts and deletes, chunk copies and repeats (deep
// nesting, long lists), line copies, splicing with another entry, and dictionary tokens put in
// or put in place of a word or number. Mutants whose outcome (qmp::fuzz::note_outcome) is new
// join the pool. The random stream is a function of the seed only, so a run is reproducible:
// same seed, same corpus, same code, same inputs. On a crash (a signal, a sanitizer report, an
// escaped exception, a timeout) the input is saved to the crash directory and the path printed.
#include "fuzz_driver.hpp"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <unordered_set>
#include <vector>

// Set by ASan/UBSan when linked with them (weak: absent in a plain build).
extern "C" void __sanitizer_set_death_callback(void (*callback)(void)) __attribute__((weak));

namespace qmp::fuzz {
namespace {

constexpr size_t kMaxPool = 4096;         // seed corpus + mutants with a new outcome
constexpr size_t kMaxOutcomeChars = 120;  // an outcome's prefix that counts
constexpr int kMaxStackedMutations = 4;
constexpr size_t kMaxRepeatChunk = 64;
constexpr int kMaxRepeats = 4096;

// Tokens every text format meets: the numbers that break ranges, and syntax.
const std::vector<std::string>& builtin_tokens() {
  static const std::vector<std::string> t = {
      "", " ", "\n", "\"", "'", "nan", "-nan", "NaN", "inf", "-inf", "infinity", "+inf", "1e308", "-1e308", "1e309",
      "1e39", "3.4028235e38", "3.5e38", "-0", "-0.0", "0", "1", "-1", "1e-46", "1e-45", "1e-320", "4.9e-324", "1e-308",
      "2147483647", "2147483648", "-2147483648", "-2147483649", "4294967296", "9223372036854775807",
      "9223372036854775808", "-9223372036854775809", "18446744073709551615", "18446744073709551616",
      "99999999999999999999999999", "1e6", "1e9", "1e12", "0x10", "0x1p3", "1e", ".", "-", "+", "1.", ".5", "1e+",
      "00", "0b1", "0o7", "1_000", "true", "false", "=", "[", "]", "{", "}", ",", "#", "\\", "\\n", "\\u0000",
      "&#10;", "&amp;", "<", ">", "/>", "</", "\t", "\r\n", std::string(1, '\0'), "\xff", "\xc3\xa9"};
  return t;
}

struct Options {
  std::vector<std::string> corpus_dirs, dict_files, files;
  long long runs = 100000;
  uint64_t seed = 1;
  size_t max_len = 16 * 1024;  // room for the nesting and count limits; longer inputs only run slower
  unsigned timeout_s = 20;
  double seconds = 0;  // > 0: run until this much time has passed instead of `runs`
  std::string crash_dir = ".";
  std::string name = "fuzz";
  bool one_line_errors = true;  // --allow-multiline-errors: look past that known finding
};

// ---- what a crash handler may touch (async-signal-safe: plain data, write(2)) ----------------
const std::string* g_current = nullptr;  // the input being run
char g_crash_path[4096] = {};
long long g_exec = 0;
uint64_t g_seed = 0;

void write_str(int fd, const char* s) { (void)!::write(fd, s, std::strlen(s)); }
void write_num(int fd, unsigned long long v) {
  char buf[24];
  int n = 0;
  do buf[n++] = char('0' + v % 10); while ((v /= 10) != 0);
  for (int i = n - 1; i >= 0; --i) (void)!::write(fd, &buf[i], 1);
}

void save_current_input() {
  const std::string* in = g_current;
  if (!in) return;
  g_current = nullptr;  // once
  if (g_crash_path[0] == '\0') return;
  const int fd = ::open(g_crash_path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd >= 0) {
    (void)!::write(fd, in->data(), in->size());
    ::close(fd);
  }
  write_str(2, "\nfuzz: CRASH at execution ");
  write_num(2, static_cast<unsigned long long>(g_exec));
  write_str(2, " (seed ");
  write_num(2, g_seed);
  write_str(2, "); input (");
  write_num(2, in->size());
  write_str(2, " bytes) saved to ");
  write_str(2, g_crash_path);
  write_str(2, "\nfuzz: reproduce with: <this binary> ");
  write_str(2, g_crash_path);
  write_str(2, "\n");
}

void on_fatal_signal(int sig) {
  save_current_input();
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

void on_timeout(int) {
  write_str(2, "\nfuzz: TIMEOUT: one input ran longer than the limit\n");
  save_current_input();
  ::_exit(70);
}

void install_crash_handlers() {
  if (__sanitizer_set_death_callback) {
    // The sanitizers own SIGSEGV & co. and report first; they call this before dying.
    __sanitizer_set_death_callback(save_current_input);
  } else {
    // An alternate stack, so a stack overflow still reaches the handler.
    static std::vector<char> alt(1 << 16);
    stack_t ss{};
    ss.ss_sp = alt.data();
    ss.ss_size = alt.size();
    sigaltstack(&ss, nullptr);
    struct sigaction sa{};
    sa.sa_handler = on_fatal_signal;
    sa.sa_flags = SA_ONSTACK;
    for (int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) sigaction(sig, &sa, nullptr);
  }
  // abort() (a failed assert, std::terminate) raises SIGABRT under the sanitizers too.
  if (__sanitizer_set_death_callback) ::signal(SIGABRT, on_fatal_signal);
  ::signal(SIGALRM, on_timeout);
}

// ---- the random stream: SplitMix64, a function of the seed only ------------------------------
struct Rng {
  uint64_t s;
  uint64_t next() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  size_t below(size_t n) { return n == 0 ? 0 : static_cast<size_t>(next() % n); }
  bool one_in(size_t n) { return below(n) == 0; }
};

// ---- outcomes --------------------------------------------------------------------------------
std::unordered_set<std::string> g_outcomes;
bool g_new_outcome = false;
bool g_check_one_line = true;

std::string normalized(std::string_view s) {
  std::string out;
  bool in_quote = false;
  for (char c : s) {
    if (out.size() >= kMaxOutcomeChars) break;
    if (c == '\'') in_quote = !in_quote;
    if (in_quote || (c >= '0' && c <= '9')) continue;
    out += c;
  }
  return out;
}

// ---- inputs ----------------------------------------------------------------------------------
std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// libFuzzer / AFL dictionary lines: name="value" or "value", escapes \\ \" \xNN; # comments.
std::vector<std::string> read_dictionary(const std::string& path) {
  std::vector<std::string> out;
  std::ifstream in(path);
  if (!in) {
    std::fprintf(stderr, "fuzz: cannot read dictionary %s\n", path.c_str());
    std::exit(2);
  }
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const size_t q = line.find('"');
    const size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    const size_t last = line.rfind('"');
    if (q == std::string::npos || last == q) {
      std::fprintf(stderr, "fuzz: %s:%d: expected name=\"value\" or \"value\"\n", path.c_str(), line_no);
      std::exit(2);
    }
    std::string v;
    for (size_t i = q + 1; i < last; ++i) {
      if (line[i] == '\\' && i + 1 < last) {
        const char e = line[++i];
        if (e == 'x' && i + 2 < last) {
          v += static_cast<char>(std::stoi(line.substr(i + 1, 2), nullptr, 16));
          i += 2;
        } else if (e == 'n') {
          v += '\n';
        } else if (e == 't') {
          v += '\t';
        } else {
          v += e;
        }
      } else {
        v += line[i];
      }
    }
    out.push_back(v);
  }
  return out;
}

// ---- mutations -------------------------------------------------------------------------------
bool word_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '.' || c == '-' ||
         c == '+';
}

class Mutator {
 public:
  Mutator(Rng& rng, const std::vector<std::string>& dict, size_t max_len) : rng_(rng), dict_(dict), max_len_(max_len) {}

  std::string mutate(std::string s, const std::string& other) {
    const int n = 1 + static_cast<int>(rng_.below(kMaxStackedMutations));
    for (int k = 0; k < n; ++k) mutate_once(s, other);
    if (s.size() > max_len_) s.resize(max_len_);
    return s;
  }

 private:
  const std::string& token() { return dict_[rng_.below(dict_.size())]; }
  size_t pos(const std::string& s) { return rng_.below(s.size() + 1); }

  // [begin, end) of the word (letters, digits, . _ + -) around a random position.
  std::pair<size_t, size_t> word_at(const std::string& s) {
    size_t b = rng_.below(s.size());
    size_t e = b;
    while (b > 0 && word_char(s[b - 1])) --b;
    while (e < s.size() && word_char(s[e])) ++e;
    return {b, e};
  }
  size_t line_start(const std::string& s, size_t p) {
    const size_t nl = p == 0 ? std::string::npos : s.rfind('\n', p - 1);
    return nl == std::string::npos ? 0 : nl + 1;
  }
  size_t line_end(const std::string& s, size_t p) {
    const size_t nl = s.find('\n', p);
    return nl == std::string::npos ? s.size() : nl + 1;
  }

  void mutate_once(std::string& s, const std::string& other) {
    static const char kSpecial[] = "<>/=\"' \n\t[]{}.,-+0123456789#eE\\&;:x";
    switch (rng_.below(14)) {
      case 0:  // flip a bit
        if (!s.empty()) s[rng_.below(s.size())] ^= static_cast<char>(1u << rng_.below(8));
        break;
      case 1:  // a random or a syntax byte
        if (!s.empty())
          s[rng_.below(s.size())] = rng_.one_in(2) ? static_cast<char>(rng_.below(256)) : kSpecial[rng_.below(sizeof kSpecial - 1)];
        break;
      case 2: {  // insert 1-4 bytes
        std::string ins;
        for (size_t k = 0, n = 1 + rng_.below(4); k < n; ++k) ins += kSpecial[rng_.below(sizeof kSpecial - 1)];
        s.insert(pos(s), ins);
        break;
      }
      case 3:  // delete a range
        if (!s.empty()) {
          const size_t p = rng_.below(s.size());
          s.erase(p, 1 + rng_.below(std::min<size_t>(64, s.size() - p)));
        }
        break;
      case 4:  // copy a range elsewhere
        if (!s.empty()) {
          const size_t p = rng_.below(s.size());
          const std::string chunk = s.substr(p, 1 + rng_.below(std::min<size_t>(128, s.size() - p)));
          s.insert(pos(s), chunk);
        }
        break;
      case 5:  // repeat a range many times: deep nesting, long lists, huge grids
        if (!s.empty()) {
          const size_t p = rng_.below(s.size());
          const std::string chunk = s.substr(p, 1 + rng_.below(std::min<size_t>(kMaxRepeatChunk, s.size() - p)));
          const size_t times = 1 + rng_.below(rng_.one_in(4) ? kMaxRepeats : 16);
          std::string rep;
          for (size_t k = 0; k < times && rep.size() + s.size() < max_len_; ++k) rep += chunk;
          s.insert(p, rep);
        }
        break;
      case 6:  // a dictionary token, inserted
        s.insert(pos(s), token());
        break;
      case 7:
      case 8: {  // a dictionary token in place of a word (a key, a number, a value)
        if (s.empty()) break;
        const auto [b, e] = word_at(s);
        s.replace(b, e - b, token());
        break;
      }
      case 9: {  // the value between two quotes, replaced
        const size_t q = s.find_first_of("\"'", pos(s));
        if (q == std::string::npos) break;
        const size_t q2 = s.find(s[q], q + 1);
        if (q2 == std::string::npos) break;
        s.replace(q + 1, q2 - q - 1, token());
        break;
      }
      case 10: {  // duplicate or delete a line
        if (s.empty()) break;
        const size_t p = rng_.below(s.size());
        const size_t b = line_start(s, p), e = line_end(s, p);
        if (rng_.one_in(2)) s.insert(b, s.substr(b, e - b)); else s.erase(b, e - b);
        break;
      }
      case 11: {  // lines of another entry, inserted at a line start
        if (other.empty()) break;
        const size_t ob = line_start(other, rng_.below(other.size()));
        size_t oe = ob;
        for (size_t k = 0, n = 1 + rng_.below(8); k < n && oe < other.size(); ++k) oe = line_end(other, oe);
        s.insert(line_start(s, pos(s)), other.substr(ob, oe - ob));
        break;
      }
      case 12:  // crossover: a prefix of this, a suffix of the other
        if (!other.empty()) s = s.substr(0, pos(s)) + other.substr(rng_.below(other.size()));
        break;
      default: {  // a number nudged: negated, scaled by a power of ten, or off by one
        if (s.empty()) break;
        const auto [b, e] = word_at(s);
        const std::string w = s.substr(b, e - b);
        if (w.empty() || !((w[0] >= '0' && w[0] <= '9') || w[0] == '-' || w[0] == '.')) break;
        static const char* kForms[] = {"-", "e30", "e-30", "e300", "1", "0", "9999999999"};
        const char* f = kForms[rng_.below(std::size(kForms))];
        s.replace(b, e - b, f[0] == '-' ? "-" + w : w + f);
        break;
      }
    }
  }

  Rng& rng_;
  const std::vector<std::string>& dict_;
  size_t max_len_;
};

// ---- running ---------------------------------------------------------------------------------
void run_one(const std::string& input, unsigned timeout_s) {
  g_current = &input;
  ::alarm(timeout_s);
  try {
    LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(input.data()), input.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "\nfuzz: an exception escaped the target: %s\n", e.what());
    save_current_input();
    std::exit(71);
  } catch (...) {
    std::fprintf(stderr, "\nfuzz: a non-std exception escaped the target\n");
    save_current_input();
    std::exit(71);
  }
  ::alarm(0);
  g_current = nullptr;
  ++g_exec;
}

[[noreturn]] void usage_error(const std::string& msg) {
  std::fprintf(stderr, "fuzz: %s\n", msg.c_str());
  std::exit(2);
}

Options parse_options(int argc, char** argv) {
  Options o;
  o.name = std::filesystem::path(argv[0]).filename().string();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage_error(a + " needs a value");
      return argv[++i];
    };
    try {
      if (a == "--corpus") o.corpus_dirs.push_back(value());
      else if (a == "--dict") o.dict_files.push_back(value());
      else if (a == "--runs") o.runs = std::stoll(value());
      else if (a == "--seed") o.seed = std::stoull(value());
      else if (a == "--max-len") o.max_len = std::stoull(value());
      else if (a == "--timeout") o.timeout_s = static_cast<unsigned>(std::stoul(value()));
      else if (a == "--seconds") o.seconds = std::stod(value());
      else if (a == "--crash-dir") o.crash_dir = value();
      else if (a == "--allow-multiline-errors") o.one_line_errors = false;
      else if (a.rfind("--", 0) == 0) usage_error("unknown option " + a);
      else o.files.push_back(a);
    } catch (const std::logic_error&) {
      usage_error("bad value for " + a);
    }
  }
  return o;
}

}  // namespace

void note_outcome(std::string_view outcome) {
  if (g_outcomes.insert(normalized(outcome)).second) g_new_outcome = true;
}

void fail(std::string_view what) {
  std::fprintf(stderr, "\nfuzz: invariant broken: %.*s\n", static_cast<int>(what.size()), what.data());
  std::abort();
}

void expect_one_line(std::string_view message) {
  if (!g_check_one_line) return;
  if (message.find('\n') != std::string_view::npos || message.find('\r') != std::string_view::npos)
    fail("an error message spans several lines: " + std::string(message));
}

}  // namespace qmp::fuzz

int main(int argc, char** argv) {
  using namespace qmp::fuzz;
  const Options o = parse_options(argc, argv);
  g_seed = o.seed;
  g_check_one_line = o.one_line_errors;
  std::snprintf(g_crash_path, sizeof g_crash_path, "%s/crash-%s-seed%llu", o.crash_dir.c_str(), o.name.c_str(),
                static_cast<unsigned long long>(o.seed));
  install_crash_handlers();

  if (!o.files.empty()) {  // reproduce: each file once (already saved: nothing to save)
    g_crash_path[0] = '\0';
    for (const std::string& f : o.files) {
      std::fprintf(stderr, "fuzz: running %s\n", f.c_str());
      run_one(read_file(f), o.timeout_s);
    }
    std::fprintf(stderr, "fuzz: %lld inputs ran without a finding\n", g_exec);
    return 0;
  }

  std::vector<std::string> pool;
  for (const std::string& dir : o.corpus_dirs) {
    if (!std::filesystem::is_directory(dir)) usage_error("corpus directory " + dir + " does not exist");
    std::vector<std::filesystem::path> paths;
    for (const auto& e : std::filesystem::directory_iterator(dir))
      if (e.is_regular_file()) paths.push_back(e.path());
    std::sort(paths.begin(), paths.end());  // the order is part of the determinism
    for (const auto& p : paths) pool.push_back(read_file(p));
  }
  if (pool.empty()) usage_error("no corpus: give --corpus DIR with at least one file");
  std::vector<std::string> dict = builtin_tokens();
  for (const std::string& f : o.dict_files) {
    const std::vector<std::string> d = read_dictionary(f);
    dict.insert(dict.end(), d.begin(), d.end());
  }
  const size_t n_seed = pool.size();

  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  for (size_t i = 0; i < n_seed; ++i) run_one(pool[i], o.timeout_s);

  Rng rng{o.seed};
  Mutator mutator(rng, dict, o.max_len);
  long long mutants = 0;
  while (o.seconds > 0 ? elapsed() < o.seconds : mutants < o.runs) {
    // Half the time from the seed corpus (valid files reach deep code), else from the pool.
    const size_t base = rng.one_in(2) ? rng.below(n_seed) : rng.below(pool.size());
    const size_t other = rng.below(pool.size());
    std::string input = mutator.mutate(pool[base], pool[other]);
    g_new_outcome = false;
    run_one(input, o.timeout_s);
    ++mutants;
    if (g_new_outcome && pool.size() < kMaxPool) pool.push_back(std::move(input));
  }
  const double s = elapsed();
  std::printf("fuzz: %s seed=%llu executions=%lld (corpus %zu + mutants %lld) outcomes=%zu pool=%zu dict=%zu "
              "seconds=%.1f exec/s=%.0f\n",
              o.name.c_str(), static_cast<unsigned long long>(o.seed), g_exec, n_seed, mutants, g_outcomes.size(),
              pool.size(), dict.size(), s, g_exec / std::max(s, 1e-9));
  return 0;
}
