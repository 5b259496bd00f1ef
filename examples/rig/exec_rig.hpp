#pragma once
/// \file examples/rig/exec_rig.hpp
/// `ExecRig`: the rig backend `exec:COMMAND`, an external program that speaks magctl-rig/1
/// (docs/rig-protocol.md) over its standard input and output.
///
///     tool ──"u(k)\n"──▶ rig's stdin        /bin/sh -c COMMAND, stderr inherited (fd 2)
///     tool ◀──"y\n"───── rig's stdout       one reply per command, strict lockstep
///
/// | step        | the rig                                       | the tool                             |
/// |-------------|-----------------------------------------------|--------------------------------------|
/// | start       | prints one line, a JSON object (the header)   | `parse_rig_header`: refuses it or makes `RigInfo` |
/// | sample k    | reads u(k), holds it (clipped) one period, prints the measurement at its end, `nan` if the sensor failed | writes u(k) (shortest round-trip fixed-point decimal), reads one line, `parse_rig_reply` |
/// | end         | exits 0 on EOF of its stdin                   | closes the rig's stdin, waits, reaps |
///
/// Timing is rig.hpp's (docs/timing.md): `apply(u)` returns the measurement at the end of the
/// period u was held for; any transport delay is the rig's own. A simulated rig is not paced:
/// it runs as fast as it is driven.
///
/// ## Edge rules (tested in exec_rig_test.cpp, all but the wait to write a command)
/// - Header: at most `rig_header_limit` = 65536 bytes before its "\n"; a JSON object with
///   `protocol` = "magctl-rig/1" (string), `sample_rate_hz`, `u_min`, `u_max` (JSON numbers,
///   finite; fs > 0; u_min < u_max: `check_rig_info`); optional strings `u_unit` ("V"),
///   `y_unit` ("um"), `name` (""); other keys are ignored. Anything else is refused, naming the key.
/// - Reply: at most `rig_reply_limit` = 256 bytes before its "\n". Surrounding spaces, tabs and
///   carriage returns are ignored; what remains is `nan` (any case, optional sign: the sensor
///   failed, `apply` returns NaN) or a finite decimal as `std::from_chars` reads it, with an
///   optional leading '+'. Empty, `inf`, out of double's range, or trailing text: a fault.
/// - Lockstep: output the rig writes before it is commanded (a second line after a reply,
///   found in the same read) is a fault of the next sample.
/// - Every wait (the header, each write, each reply) ends after `reply_timeout_s` (10 s).
///
/// ## Faults
/// A reply that is not a number, a line too long, no reply in time, a closed pipe or a rig that
/// exited is an `Error` naming the sample: "rig: sample 17: reply \"abc\" is not a number",
/// "rig: sample 1234: no reply within 10 s", "rig: sample 5: the rig exited with status 2
/// before replying". Then, while the rig lives, the rest command (`RigInfo::rest_command()`) is
/// written without waiting, its stdin closed, `exit_timeout_s` given to exit, and its process
/// group killed (SIGKILL) and the child reaped; `Rig::apply` returns the same error from then on.
///
/// ## Guarantees
/// - Never blocks longer than the timeouts; never leaves a zombie: the destructor closes the
///   rig's stdin (EOF: the rig exits 0), waits `exit_timeout_s`, kills its process group and
///   reaps it.
/// - SIGPIPE never kills the calling program; `ExecRigOptions::sigpipe` chooses how:
///   `ignore` (default): `start` sets SIGPIPE to SIG_IGN for the process if it was SIG_DFL (a
///   handler or SIG_IGN already there is left alone; nothing is restored later) — no cost per
///   sample; `block_per_write`: the dispositions are not touched, SIGPIPE is blocked in the
///   calling thread around each write and one the write raised is consumed — two more system
///   calls per sample (4 us on the machine of docs/rig-protocol.md). Either way a write to a rig
///   that closed its stdin is EPIPE, a fault. The rig starts with an empty signal mask and
///   SIGPIPE at its default.
/// - The rig runs in its own process group (so a rig that is a shell running a program is
///   killed whole); Ctrl-C at a terminal therefore reaches the tool, not the rig, which sees
///   EOF when the tool ends and exits as the protocol says. Debian's /bin/sh stays as the
///   command's parent: `pid()` is the shell's unless COMMAND begins with `exec`.
/// - No threads; one `poll` per wait, after up to 30 µs of non-blocking reads (a simulated rig's
///   reply usually arrives within them; sleeping costs a wake-up); reads are buffered (up to
///   128 KiB at a time).
///
/// Host-only (POSIX): examples/, not include/. One thread at a time may use an `ExecRig`.

#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <spawn.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>

#include <nlohmann/json.hpp>

#include "magctl/commission/rig.hpp"
#include "magctl/core/error.hpp"

extern char** environ;

namespace magctl::commission {

/// The protocol's name, as the header's "protocol" must state it.
inline constexpr std::string_view rig_protocol = "magctl-rig/1";
/// Longest header line, in bytes before its "\n".
inline constexpr std::size_t rig_header_limit = 65536;
/// Longest reply line, in bytes before its "\n".
inline constexpr std::size_t rig_reply_limit = 256;

/// How a write to a rig that closed its stdin is kept from killing the program with SIGPIPE.
enum class SigpipeHandling {
  ignore,           ///< `start` sets SIGPIPE to SIG_IGN if it is SIG_DFL (process-wide, kept)
  block_per_write,  ///< dispositions untouched; SIGPIPE blocked around each write (2 syscalls)
};

struct ExecRigOptions {
  double reply_timeout_s = 10;  ///< the header, each write and each reply; finite, > 0
  double exit_timeout_s = 1;    ///< after closing the rig's stdin, before SIGKILL; finite, >= 0
  SigpipeHandling sigpipe = SigpipeHandling::ignore;
};

namespace detail {

/// At most 40 bytes of `text` between quotes, bytes outside printable ASCII as \xNN, "..."
/// when cut: safe to put in a 240-byte message.
class Excerpt {
 public:
  explicit Excerpt(std::string_view text) noexcept {
    constexpr std::size_t shown = 40;
    put('"');
    for (std::size_t i = 0; i < text.size() && i < shown; ++i) {
      const auto c = static_cast<unsigned char>(text[i]);
      if (c >= 0x20 && c < 0x7f && c != '"' && c != '\\') {
        put(static_cast<char>(c));
      } else {
        constexpr char hex[] = "0123456789abcdef";
        put('\\');
        if (c == '"' || c == '\\') {
          put(static_cast<char>(c));
        } else {
          put('x');
          put(hex[c >> 4]);
          put(hex[c & 15]);
        }
      }
    }
    put('"');
    if (text.size() > shown) {
      put('.');
      put('.');
      put('.');
    }
  }
  [[nodiscard]] std::string_view view() const noexcept { return {buf_, size_}; }

 private:
  void put(char c) noexcept { buf_[size_++] = c; }
  char buf_[4 * 40 + 8] = {};
  std::size_t size_ = 0;
};

[[nodiscard]] inline double monotonic_seconds() noexcept {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

/// Milliseconds for poll() until `deadline` (rounded up, so a wait never ends early).
[[nodiscard]] inline int poll_ms(double deadline) noexcept {
  const double left = deadline - monotonic_seconds();
  if (!(left > 0)) return 0;
  return static_cast<int>(std::min(std::ceil(left * 1e3), static_cast<double>(INT_MAX)));
}

[[nodiscard]] inline std::string_view trim(std::string_view s) noexcept {
  constexpr std::string_view blank = " \t\r";
  const auto first = s.find_first_not_of(blank);
  if (first == std::string_view::npos) return {};
  return s.substr(first, s.find_last_not_of(blank) - first + 1);
}

/// SIG_IGN for SIGPIPE if it is SIG_DFL (SigpipeHandling::ignore).
inline void ignore_default_sigpipe() noexcept {
  struct sigaction current {};
  if (sigaction(SIGPIPE, nullptr, &current) != 0) return;
  if ((current.sa_flags & SA_SIGINFO) == 0 && current.sa_handler == SIG_DFL) {
    struct sigaction ignore {};
    ignore.sa_handler = SIG_IGN;
    sigemptyset(&ignore.sa_mask);
    sigaction(SIGPIPE, &ignore, nullptr);
  }
}

/// `write(2)` with SIGPIPE blocked in this thread: a rig that closed its stdin gives EPIPE,
/// never a signal. A SIGPIPE the write raised is consumed before the old mask returns, unless
/// one was already pending (then it is the caller's and stays).
[[nodiscard]] inline ssize_t write_no_sigpipe(int fd, const char* data, std::size_t size) noexcept {
  sigset_t pipe_set, old_mask;
  sigemptyset(&pipe_set);
  sigaddset(&pipe_set, SIGPIPE);
  pthread_sigmask(SIG_BLOCK, &pipe_set, &old_mask);
  bool was_pending = false;
  if (sigismember(&old_mask, SIGPIPE) == 1) {  // already blocked: a pending one may be the caller's
    sigset_t pending;
    sigpending(&pending);
    was_pending = sigismember(&pending, SIGPIPE) == 1;
  }
  const ssize_t n = ::write(fd, data, size);
  const int saved = errno;
  if (n < 0 && saved == EPIPE && !was_pending) {
    const timespec zero{};
    while (sigtimedwait(&pipe_set, nullptr, &zero) < 0 && errno == EINTR) {
    }
  }
  pthread_sigmask(SIG_SETMASK, &old_mask, nullptr);
  errno = saved;
  return n;
}

/// How a rig process ended: by itself (status or signal), or it had to be killed.
struct RigExit {
  enum Kind { still_running, exited, signalled, unknown } kind = still_running;
  int number = 0;  ///< the exit status or the signal
};

}  // namespace detail

/// Reads a magctl-rig/1 header line (without its "\n"); refuses it naming the key and the rule.
[[nodiscard]] inline Result<RigInfo> parse_rig_header(std::string_view line) {
  using nlohmann::json;
  if (line.size() > rig_header_limit)
    return make_error(ErrorCode::parse_error, "rig: header: the first line is longer than ", rig_header_limit, " bytes");
  const json doc = json::parse(line.begin(), line.end(), nullptr, false);
  if (doc.is_discarded())
    return make_error(ErrorCode::parse_error, "rig: header: the first line is not valid JSON: ", detail::Excerpt(line).view());
  if (!doc.is_object())
    return make_error(ErrorCode::parse_error, "rig: header: the first line is not a JSON object: ", detail::Excerpt(line).view());

  const auto member = [&](const char* key, bool required, json::value_t type, const char* type_name) -> Result<const json*> {
    const auto it = doc.find(key);
    if (it == doc.end()) {
      if (required) return make_error(ErrorCode::parse_error, "rig: header: required key \"", key, "\" is missing");
      return static_cast<const json*>(nullptr);
    }
    const bool ok = type == json::value_t::number_float ? it->is_number() : it->type() == type;
    if (!ok) return make_error(ErrorCode::parse_error, "rig: header: \"", key, "\" must be ", type_name, ", not ", it->type_name());
    return &*it;
  };

  auto protocol = member("protocol", true, json::value_t::string, "a string");
  if (!protocol) return protocol.error();
  if (const auto& p = (*protocol)->get_ref<const std::string&>(); p != rig_protocol)
    return make_error(ErrorCode::parse_error, "rig: header: protocol ", detail::Excerpt(p).view(), " is not \"", rig_protocol, "\"");

  RigInfo info;
  const std::pair<const char*, double*> numbers[] = {
      {"sample_rate_hz", &info.sample_rate_hz}, {"u_min", &info.u_min}, {"u_max", &info.u_max}};
  for (const auto& [key, out] : numbers) {
    auto v = member(key, true, json::value_t::number_float, "a number");
    if (!v) return v.error();
    *out = (*v)->get<double>();
  }
  const std::pair<const char*, std::string*> strings[] = {{"u_unit", &info.u_unit}, {"y_unit", &info.y_unit}, {"name", &info.name}};
  for (const auto& [key, out] : strings) {
    auto v = member(key, false, json::value_t::string, "a string");
    if (!v) return v.error();
    if (*v) *out = (*v)->get<std::string>();
  }
  // The rule lives in check_rig_info; its message gains the "header: " of this step.
  if (auto ok = check_rig_info(info); !ok) {
    std::string_view what = ok.error().what();
    if (what.starts_with("rig: ")) what.remove_prefix(5);
    return make_error(ok.error().code, "rig: header: ", what);
  }
  return info;
}

/// Reads a magctl-rig/1 reply line (without its "\n"): the measurement, NaN for `nan` (the
/// sensor failed), nullopt when it is not a number (a fault). Rules: the file comment.
[[nodiscard]] inline std::optional<double> parse_rig_reply(std::string_view line) noexcept {
  std::string_view s = detail::trim(line);
  if (!s.empty() && s.front() == '+') {
    s.remove_prefix(1);
    if (!s.empty() && (s.front() == '+' || s.front() == '-')) return std::nullopt;
  }
  std::string_view word = s;
  if (!word.empty() && word.front() == '-') word.remove_prefix(1);
  if (word.size() == 3 && (word[0] | 0x20) == 'n' && (word[1] | 0x20) == 'a' && (word[2] | 0x20) == 'n')
    return std::numeric_limits<double>::quiet_NaN();
  double value = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), value, std::chars_format::general);
  if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(value) || s.empty()) return std::nullopt;
  return value;
}

/// The backend `exec:COMMAND`: a child process speaking magctl-rig/1 (see the file comment).
class ExecRig final : public Rig {
 public:
  /// Starts `/bin/sh -c command` and reads its header (within `reply_timeout_s`).
  [[nodiscard]] static Result<std::unique_ptr<ExecRig>> start(const std::string& command, ExecRigOptions options = {}) {
    if (!std::isfinite(options.reply_timeout_s) || !(options.reply_timeout_s > 0))
      return make_error(ErrorCode::invalid_argument, "ExecRig: reply_timeout_s = ", options.reply_timeout_s, " must be finite and > 0");
    if (!std::isfinite(options.exit_timeout_s) || !(options.exit_timeout_s >= 0))
      return make_error(ErrorCode::invalid_argument, "ExecRig: exit_timeout_s = ", options.exit_timeout_s, " must be finite and >= 0");
    if (options.sigpipe == SigpipeHandling::ignore) detail::ignore_default_sigpipe();
    std::unique_ptr<ExecRig> rig(new ExecRig(options));
    if (auto ok = rig->spawn(command); !ok) return ok.error();
    if (auto ok = rig->read_header(); !ok) return ok.error();
    return rig;
  }

  ~ExecRig() override {
    if (!reaped_) {
      close_fd(to_rig_);
      if (!wait_exit(options_.exit_timeout_s)) kill_and_reap();
    }
    close_fd(to_rig_);
    close_fd(from_rig_);
  }

  [[nodiscard]] const RigInfo& info() const noexcept override { return info_; }
  /// The child's process id (the shell running COMMAND, or COMMAND when the shell execs it).
  [[nodiscard]] pid_t pid() const noexcept { return pid_; }

 protected:
  [[nodiscard]] Result<double> do_apply(double u, std::int64_t k) override {
    if (begin_ != end_) return fault(k, ErrorCode::parse_error, "the rig wrote ", excerpt_pending().view(), " before it was commanded");
    const double deadline = detail::monotonic_seconds() + options_.reply_timeout_s;
    char command[command_limit];
    // Below 10⁻¹² of the command span a value is 0 for any converter: written as 0, so that a
    // rig reading lines into a small buffer never meets 1e-300's 300 digits.
    if (std::abs(u) < 1e-12 * (info_.u_max - info_.u_min)) u = 0;
    const auto [last, ec] = std::to_chars(command, command + sizeof command - 1, u, std::chars_format::fixed);
    if (ec != std::errc()) return fault(k, ErrorCode::invalid_argument, "command could not be formatted");
    *last = '\n';
    if (const Io w = write_all(command, static_cast<std::size_t>(last + 1 - command), deadline); w != Io::ok)
      return io_fault(k, w, true);
    std::string_view line;
    if (const Io r = read_line(rig_reply_limit, deadline, line); r != Io::ok) return io_fault(k, r, false, line);
    const auto y = parse_rig_reply(line);
    if (!y) return fault(k, ErrorCode::parse_error, "reply ", detail::Excerpt(line).view(), " is not a number");
    return *y;
  }

 private:
  enum class Io { ok, timeout, closed, too_long, failed };

  explicit ExecRig(ExecRigOptions options) : options_(options), buffer_(new char[buffer_size]) {}

  static constexpr std::size_t buffer_size = 2 * rig_header_limit;
  static constexpr double spin_s = 30e-6;  // non-blocking reads before a poll (see the header)
  // A command line: the shortest fixed-point decimal that reads back as the same double (no
  // exponent: "a decimal number"), at most 309 integer and 1074 fraction digits.
  static constexpr std::size_t command_limit = 1400;

  static void close_fd(int& fd) noexcept {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }

  /// A descriptor >= 3 with close-on-exec, so dup2 onto 0 or 1 in the child always applies.
  [[nodiscard]] static int above_stdio(int fd) noexcept {
    if (fd > 2) return fd;
    const int moved = fcntl(fd, F_DUPFD_CLOEXEC, 3);
    ::close(fd);
    return moved;
  }

  [[nodiscard]] Status spawn(const std::string& command) {
    int in_pipe[2], out_pipe[2];  // in: tool -> rig's stdin; out: rig's stdout -> tool
    if (pipe2(in_pipe, O_CLOEXEC) != 0)
      return make_error(ErrorCode::io_error, "rig: cannot create a pipe: ", std::strerror(errno));
    if (pipe2(out_pipe, O_CLOEXEC) != 0) {
      const int e = errno;
      ::close(in_pipe[0]);
      ::close(in_pipe[1]);
      return make_error(ErrorCode::io_error, "rig: cannot create a pipe: ", std::strerror(e));
    }
    for (int* fd : {&in_pipe[0], &in_pipe[1], &out_pipe[0], &out_pipe[1]}) *fd = above_stdio(*fd);
    to_rig_ = in_pipe[1];
    from_rig_ = out_pipe[0];
    int child_in = in_pipe[0], child_out = out_pipe[1];
    if (to_rig_ < 0 || from_rig_ < 0 || child_in < 0 || child_out < 0) {
      close_fd(child_in);
      close_fd(child_out);
      return make_error(ErrorCode::io_error, "rig: cannot move the pipes above the standard streams");
    }

    posix_spawn_file_actions_t actions;
    posix_spawnattr_t attr;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, child_in, 0);
    posix_spawn_file_actions_adddup2(&actions, child_out, 1);
    posix_spawnattr_init(&attr);
    sigset_t none, pipe_set;
    sigemptyset(&none);
    sigemptyset(&pipe_set);
    sigaddset(&pipe_set, SIGPIPE);
    posix_spawnattr_setsigmask(&attr, &none);
    posix_spawnattr_setsigdefault(&attr, &pipe_set);
    posix_spawnattr_setpgroup(&attr, 0);
    posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF | POSIX_SPAWN_SETPGROUP);
    std::string arg0 = "sh", arg1 = "-c", arg2 = command;
    char* argv[] = {arg0.data(), arg1.data(), arg2.data(), nullptr};
    const int rc = posix_spawn(&pid_, "/bin/sh", &actions, &attr, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    posix_spawnattr_destroy(&attr);
    close_fd(child_in);
    close_fd(child_out);
    if (rc != 0) {
      pid_ = -1;
      reaped_ = true;
      return make_error(ErrorCode::io_error, "rig: cannot start /bin/sh: ", std::strerror(rc));
    }
    reaped_ = false;
    // Non-blocking ends: every wait is a poll() with the deadline, never a blocking call.
    fcntl(to_rig_, F_SETFL, fcntl(to_rig_, F_GETFL) | O_NONBLOCK);
    fcntl(from_rig_, F_SETFL, fcntl(from_rig_, F_GETFL) | O_NONBLOCK);
    return {};
  }

  [[nodiscard]] Status read_header() {
    std::string_view line;
    const double deadline = detail::monotonic_seconds() + options_.reply_timeout_s;
    const Io r = read_line(rig_header_limit, deadline, line);
    if (r != Io::ok) {
      const auto partial = std::string_view(buffer_.get() + begin_, end_ - begin_);
      switch (r) {
        case Io::timeout:
          shut_down();
          return make_error(ErrorCode::timeout, "rig: header: no line within ", options_.reply_timeout_s, " s");
        case Io::too_long:
          shut_down();
          return make_error(ErrorCode::parse_error, "rig: header: the first line is longer than ", rig_header_limit, " bytes");
        case Io::closed: {
          const Excerpt text(partial);
          const auto how = closed_shut_down();
          if (partial.empty()) return exit_error("rig: header: ", how, "its output", "before its header line");
          return exit_error("rig: header: ", how, "its output", "before ending its header line: ", text.view());
        }
        default:
          shut_down();
          return make_error(ErrorCode::io_error, "rig: header: reading the rig's output failed: ", std::strerror(errno_));
      }
    }
    auto info = parse_rig_header(line);
    if (!info) {
      shut_down();
      return info.error();
    }
    info_ = std::move(*info);
    return {};
  }

  using Excerpt = detail::Excerpt;

  [[nodiscard]] Excerpt excerpt_pending() const noexcept {
    return Excerpt(std::string_view(buffer_.get() + begin_, end_ - begin_));
  }

  [[nodiscard]] ssize_t write_safely(const char* data, std::size_t size) const noexcept {
    if (options_.sigpipe == SigpipeHandling::block_per_write) return detail::write_no_sigpipe(to_rig_, data, size);
    return ::write(to_rig_, data, size);
  }

  /// Writes all of `data`, waiting for room in the pipe until `deadline`.
  [[nodiscard]] Io write_all(const char* data, std::size_t size, double deadline) noexcept {
    while (size > 0) {
      const ssize_t n = write_safely(data, size);
      if (n > 0) {
        data += n;
        size -= static_cast<std::size_t>(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno == EPIPE) return Io::closed;
      if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
        errno_ = errno;
        return Io::failed;
      }
      pollfd p{to_rig_, POLLOUT, 0};
      const int ready = ::poll(&p, 1, detail::poll_ms(deadline));
      if (ready == 0) return Io::timeout;
      if (ready < 0 && errno != EINTR) {
        errno_ = errno;
        return Io::failed;
      }
    }
    return Io::ok;
  }

  /// The next line (without "\n") into `line`, valid until the next read; at most `limit`
  /// bytes (`too_long`: `line` holds what was read); waits for data until `deadline`.
  [[nodiscard]] Io read_line(std::size_t limit, double deadline, std::string_view& line) noexcept {
    char* const buf = buffer_.get();
    for (;;) {
      if (const void* nl = std::memchr(buf + scan_, '\n', end_ - scan_)) {
        const auto at = static_cast<std::size_t>(static_cast<const char*>(nl) - buf);
        line = std::string_view(buf + begin_, at - begin_);
        begin_ = scan_ = at + 1;
        if (begin_ == end_) begin_ = scan_ = end_ = 0;  // the usual case: the reply was all there was
        return line.size() > limit ? Io::too_long : Io::ok;
      }
      scan_ = end_;
      if (end_ - begin_ > limit) {
        line = std::string_view(buf + begin_, end_ - begin_);
        return Io::too_long;
      }
      if (end_ == buffer_size) {  // make room: what is pending is shorter than the limit
        std::memmove(buf, buf + begin_, end_ - begin_);
        end_ -= begin_;
        scan_ = end_;
        begin_ = 0;
      }
      // A simulated rig answers within microseconds: a few non-blocking reads first (for up to
      // `spin_s`), and only then sleep in poll — its wake-up costs as much as the round trip.
      ssize_t n = -1;
      errno = EAGAIN;
      for (const double spin_end = detail::monotonic_seconds() + spin_s;;) {
        n = ::read(from_rig_, buf + end_, buffer_size - end_);
        if (n >= 0 || (errno != EAGAIN && errno != EWOULDBLOCK)) break;
        if (detail::monotonic_seconds() >= spin_end) break;
      }
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        pollfd p{from_rig_, POLLIN, 0};
        const int ready = ::poll(&p, 1, detail::poll_ms(deadline));
        if (ready == 0) return Io::timeout;
        if (ready < 0) {
          if (errno == EINTR) continue;
          errno_ = errno;
          return Io::failed;
        }
        n = ::read(from_rig_, buf + end_, buffer_size - end_);
      }
      if (n > 0) {
        end_ += static_cast<std::size_t>(n);
      } else if (n == 0) {
        return Io::closed;
      } else if (errno != EINTR && errno != EAGAIN && errno != EWOULDBLOCK) {
        errno_ = errno;
        return Io::failed;
      }
    }
  }

  /// Waits up to `seconds` for the child to exit; true once it is reaped.
  bool wait_exit(double seconds) noexcept {
    if (reaped_) return true;
    const double deadline = detail::monotonic_seconds() + seconds;
    long pause_ns = 20'000;
    for (;;) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        reaped_ = true;
        if (WIFEXITED(status)) exit_ = {detail::RigExit::exited, WEXITSTATUS(status)};
        else if (WIFSIGNALED(status)) exit_ = {detail::RigExit::signalled, WTERMSIG(status)};
        else exit_ = {detail::RigExit::unknown, 0};
        return true;
      }
      if (r < 0 && errno == EINTR) continue;
      if (r < 0) {  // ECHILD: reaped elsewhere (SIGCHLD ignored); nothing of ours is left
        reaped_ = true;
        exit_ = {detail::RigExit::unknown, 0};
        return true;
      }
      const double left = deadline - detail::monotonic_seconds();
      if (!(left > 0)) return false;
      const long ns = std::min(pause_ns, static_cast<long>(left * 1e9) + 1);
      const timespec pause{0, ns};
      nanosleep(&pause, nullptr);
      pause_ns = std::min(pause_ns * 2, 10'000'000L);
    }
  }

  void kill_and_reap() noexcept {
    if (reaped_) return;
    ::kill(-pid_, SIGKILL);  // the group: a shell and the program it started
    ::kill(pid_, SIGKILL);   // and the child itself, should it have left the group
    int status = 0;
    while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
    }
    reaped_ = true;
  }

  /// After a fault: the rest command without waiting, EOF, a bounded wait, then SIGKILL and
  /// reap. Returns how the rig ended (`still_running`: it had to be killed).
  detail::RigExit shut_down() noexcept {
    if (!reaped_ && to_rig_ >= 0) {
      char rest[command_limit];
      const auto [last, ec] = std::to_chars(rest, rest + sizeof rest - 1, info_.rest_command(), std::chars_format::fixed);
      if (ec == std::errc()) {
        *last = '\n';
        (void)write_safely(rest, static_cast<std::size_t>(last + 1 - rest));
      }
    }
    close_fd(to_rig_);
    detail::RigExit how{};
    if (wait_exit(options_.exit_timeout_s)) how = exit_;
    kill_and_reap();
    close_fd(from_rig_);
    begin_ = end_ = scan_ = 0;
    return how;
  }

  /// After a closed pipe: `exit_timeout_s` for the rig to exit by itself (its status is then
  /// what the error reports), else the usual shut-down (`still_running`: it closed the pipe
  /// but lived on).
  detail::RigExit closed_shut_down() noexcept {
    if (wait_exit(options_.exit_timeout_s)) {
      shut_down();
      return exit_;
    }
    shut_down();
    return {};
  }

  /// "the rig exited with status 2 before replying", or "the rig closed its output before
  /// replying" when it was still running after `exit_timeout_s` (and was killed).
  template <class... Parts>
  [[nodiscard]] static Error exit_error(std::string_view prefix, detail::RigExit how, std::string_view pipe, const Parts&... what) {
    switch (how.kind) {
      case detail::RigExit::exited: return make_error(ErrorCode::io_error, prefix, "the rig exited with status ", how.number, " ", what...);
      case detail::RigExit::signalled: return make_error(ErrorCode::io_error, prefix, "the rig was killed by signal ", how.number, " ", what...);
      default: return make_error(ErrorCode::io_error, prefix, "the rig closed ", pipe, " ", what...);
    }
  }

  template <class... Parts>
  [[nodiscard]] Error fault(std::int64_t k, ErrorCode code, const Parts&... what) {
    Error e = make_error(code, "rig: sample ", k, ": ", what...);
    shut_down();
    return e;
  }

  /// A failed write of the command (`writing`) or read of its reply.
  [[nodiscard]] Error io_fault(std::int64_t k, Io io, bool writing, std::string_view text = {}) {
    switch (io) {
      case Io::timeout:
        if (writing) return fault(k, ErrorCode::timeout, "the rig did not read its command within ", options_.reply_timeout_s, " s");
        return fault(k, ErrorCode::timeout, "no reply within ", options_.reply_timeout_s, " s");
      case Io::too_long: {
        const Excerpt shown(text);
        return fault(k, ErrorCode::parse_error, "reply longer than ", rig_reply_limit, " bytes: ", shown.view());
      }
      case Io::closed: {
        Message where;
        where << "rig: sample " << k << ": ";
        const auto how = closed_shut_down();
        return exit_error(where.view(), how, writing ? "its input" : "its output", writing ? "before reading its command" : "before replying");
      }
      default: {
        const int e = errno_;
        return fault(k, ErrorCode::io_error, writing ? "writing the command failed: " : "reading the reply failed: ", std::strerror(e));
      }
    }
  }

  ExecRigOptions options_;
  RigInfo info_;
  pid_t pid_ = -1;
  bool reaped_ = true;
  detail::RigExit exit_{};
  int to_rig_ = -1, from_rig_ = -1;
  int errno_ = 0;
  std::unique_ptr<char[]> buffer_;
  std::size_t begin_ = 0, end_ = 0, scan_ = 0;  // pending bytes [begin_, end_); scanned up to scan_
};

}  // namespace magctl::commission
