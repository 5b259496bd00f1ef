#pragma once
/// \file examples/common/output_file.hpp
/// How every tool writes its output files, checks its paths and its stdout (POSIX; the tools'
/// side only, never include/). docs/tools.md, "Output files", states the rule for users.
///
///     std::optional<std::string> write_output_file(path, content)      // the whole file at once
///     OutputFile                                                       // the same rules, in pieces
///     ScratchFile                                                      // a named temporary for a helper program
///     std::optional<std::string> check_output_path(path)               // before a long run
///     std::optional<std::string> check_distinct_paths(inputs, outputs) // usage check
///     bool flush_ok(out)                                               // stdout really written
///
/// Every function returns std::nullopt on success and otherwise one message naming the path
/// and the system's reason (strerror): "run.csv: cannot be written: No space left on device".
///
/// The rule, by what `path` names when the tool writes it:
///
/// | path names                         | written how                                              |
/// |------------------------------------|----------------------------------------------------------|
/// | nothing yet                        | PATH.tmp.XXXXXX (mkstemp, same directory), fsync, rename; mode 0666 & ~umask |
/// | a regular file                     | the same, keeping the file's mode (and owner, where allowed) |
/// | a FIFO, a character or block device, a socket | in place: opened and written, never replaced |
/// | a symlink                          | its target, by these rules; the link stays               |
/// | a name under /proc (/dev/stdout, /dev/fd/N) | in place (an open file: appended to if regular) |
/// | a directory                        | refused                                                  |
///
/// A failure (open, short write, ENOSPC, fsync, close, rename) leaves the old file as it was
/// and removes the temporary. While a temporary exists, SIGINT, SIGTERM and SIGHUP remove it
/// before the program dies by the signal (a fixed table of paths and an async-signal-safe
/// handler, installed where the signal's disposition is still the default), so an interrupted
/// tool leaves either the old file or the new one under the final name, and no stray temporary.
#include <array>
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstddef>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <optional>
#include <ostream>
#include <span>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>

#include <fcntl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/un.h>
#include <unistd.h>

namespace magctl::tools {

namespace output_detail {

// ---------------------------------------------------------------------------------------------
// Signal cleanup: the temporaries that exist now, in a table the handler can read.

inline constexpr std::size_t max_temporaries = 16;
inline constexpr std::size_t max_temporary_path = 4096;
enum : int { slot_free = 0, slot_filling = 1, slot_live = 2 };
inline std::array<std::atomic<int>, max_temporaries> temp_state{};
inline char temp_paths[max_temporaries][max_temporary_path];

static_assert(std::atomic<int>::is_always_lock_free, "the signal handler reads the table's states");

/// Unlinks every live temporary, then dies by the same signal with its default disposition.
/// Only async-signal-safe calls: unlink, signal, raise.
inline void remove_temporaries_and_die(int sig) noexcept {
  for (std::size_t i = 0; i < max_temporaries; ++i)
    if (temp_state[i].load(std::memory_order_acquire) == slot_live) ::unlink(temp_paths[i]);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

/// Checked at every registration (three sigaction calls), so a disposition that becomes the
/// default later (a child process resetting it) is covered too.
inline void install_handlers() noexcept {
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) {
    struct sigaction old{};
    if (::sigaction(sig, nullptr, &old) != 0 || old.sa_handler != SIG_DFL || (old.sa_flags & SA_SIGINFO) != 0)
      continue;  // ignored, or the program has its own handler: leave it
    struct sigaction sa{};
    sa.sa_handler = remove_temporaries_and_die;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESETHAND | SA_NODEFER;  // the re-raise inside the handler is delivered at once
    ::sigaction(sig, &sa, nullptr);
  }
}

/// Puts `path` in the table; the slot, or -1 when the table is full or the path too long (the
/// file is then still written, only not removed on a signal).
inline int register_temporary(const std::string& path) noexcept {
  install_handlers();
  if (path.size() >= max_temporary_path) return -1;
  for (std::size_t i = 0; i < max_temporaries; ++i) {
    int expected = slot_free;
    if (temp_state[i].compare_exchange_strong(expected, slot_filling, std::memory_order_acq_rel)) {
      std::memcpy(temp_paths[i], path.c_str(), path.size() + 1);
      temp_state[i].store(slot_live, std::memory_order_release);
      return static_cast<int>(i);
    }
  }
  return -1;
}

inline void unregister_temporary(int slot) noexcept {
  if (slot >= 0) temp_state[static_cast<std::size_t>(slot)].store(slot_free, std::memory_order_release);
}

// ---------------------------------------------------------------------------------------------
// Resolving what a path names

inline std::string failure(const std::string& path, std::string_view what, int err) {
  std::string m = path;
  m += ": ";
  m += what;
  m += ": ";
  m += std::strerror(err);
  return m;
}

enum class Kind { absent, regular, in_place, directory };

/// What the tool will write: `file` is the path to create, replace or open (a symlink's final
/// target; for `in_place`, the path as given, which the kernel resolves).
struct Target {
  Kind kind = Kind::absent;
  std::string file;
  mode_t mode = 0;
  uid_t uid = 0;
  gid_t gid = 0;
  bool append = false;  ///< a regular file reached through /proc: an open file, appended to
};

inline bool under_proc(std::string_view p) { return p.substr(0, 6) == "/proc/"; }

/// Follows `path`'s symlinks by their text (so that a dangling link's target is created beside
/// it), up to 40 of them as the kernel does.
inline std::optional<std::string> resolve(const std::string& path, Target& out) {
  if (path.empty()) return std::string("(empty file name): cannot be written: ") + std::strerror(ENOENT);
  std::string p = path;
  for (int depth = 0;; ++depth) {
    struct stat st{};
    if (::lstat(p.c_str(), &st) != 0) {
      if (errno != ENOENT) return failure(path, "cannot be examined", errno);
      out = {Kind::absent, p, 0, 0, 0, false};
      return std::nullopt;
    }
    if (S_ISLNK(st.st_mode) && under_proc(p)) {
      // /dev/stdout, /dev/fd/N, /proc/self/fd/N: an open file (a pipe, a terminal, a file the
      // shell redirected to): never replaced, written where the descriptor points.
      struct stat final_st{};
      if (::stat(path.c_str(), &final_st) != 0) return failure(path, "cannot be examined", errno);
      if (S_ISDIR(final_st.st_mode)) return failure(path, "cannot be written", EISDIR);
      out = {Kind::in_place, path, 0, 0, 0, S_ISREG(final_st.st_mode)};
      return std::nullopt;
    }
    if (!S_ISLNK(st.st_mode)) {
      if (S_ISDIR(st.st_mode)) return failure(path, "cannot be written", EISDIR);
      out = {S_ISREG(st.st_mode) ? Kind::regular : Kind::in_place, p, static_cast<mode_t>(st.st_mode & 07777),
             st.st_uid, st.st_gid, false};
      return std::nullopt;
    }
    if (depth >= 40) return failure(path, "cannot be written", ELOOP);
    std::string link(static_cast<std::size_t>(st.st_size > 0 ? st.st_size : 255) + 1, '\0');
    const ssize_t n = ::readlink(p.c_str(), link.data(), link.size());
    if (n < 0) return failure(path, "cannot be examined", errno);
    link.resize(static_cast<std::size_t>(n));
    if (link.empty()) return failure(path, "cannot be written", ENOENT);
    if (link.front() == '/') {
      p = std::move(link);
    } else {
      const std::size_t slash = p.rfind('/');
      p = slash == std::string::npos ? link : p.substr(0, slash + 1) + link;
    }
  }
}

inline mode_t new_file_mode() noexcept {
  const mode_t mask = ::umask(0);
  ::umask(mask);
  return static_cast<mode_t>(0666 & ~mask);
}

/// write(2) until everything is written; false with errno set otherwise.
inline bool write_all(int fd, std::string_view data) noexcept {
  while (!data.empty()) {
    const ssize_t n = ::write(fd, data.data(), data.size());
    if (n < 0) {
      if (errno == EINTR) continue;
      return false;
    }
    if (n == 0) {
      errno = EIO;
      return false;
    }
    data.remove_prefix(static_cast<std::size_t>(n));
  }
  return true;
}

inline int open_in_place(const Target& t) noexcept {
  struct stat st{};
  if (!t.append && ::stat(t.file.c_str(), &st) == 0 && S_ISSOCK(st.st_mode)) {
    // A socket is connected to, not opened.
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (t.file.size() >= sizeof addr.sun_path) {
      errno = ENAMETOOLONG;
      return -1;
    }
    std::memcpy(addr.sun_path, t.file.c_str(), t.file.size() + 1);
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) return -1;
    if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
      const int e = errno;
      ::close(fd);
      errno = e;
      return -1;
    }
    return fd;
  }
  int fd;
  do {
    fd = ::open(t.file.c_str(), O_WRONLY | O_NOCTTY | O_CLOEXEC | (t.append ? O_APPEND : 0));
  } while (fd < 0 && errno == EINTR);
  return fd;
}

}  // namespace output_detail

/// One output, written by the rule of the file comment in pieces: `open`, any number of
/// `write`, then `commit`. Destroyed uncommitted (or after a failure), it removes its temporary
/// and leaves the old file as it was. `stage` instead gives a temporary another program may
/// write by name (gnuplot's PNG): `commit` then moves it by the same rule.
class OutputFile {
 public:
  OutputFile() = default;
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;
  ~OutputFile() { discard(); }

  /// Opens `path` for writing: a temporary beside a regular (or new) file, the file itself when
  /// it is written in place. Nothing under the final name changes before `commit`.
  [[nodiscard]] std::optional<std::string> open(const std::string& path) { return start(path, false); }

  /// As `open`, but always through a temporary file with a name (`temp_path()`): beside the
  /// target, or in the temporary directory when the target is written in place (`commit` then
  /// copies it there).
  [[nodiscard]] std::optional<std::string> stage(const std::string& path) { return start(path, true); }

  /// The temporary's name (empty when writing in place).
  [[nodiscard]] const std::string& temp_path() const noexcept { return temp_; }

  [[nodiscard]] std::optional<std::string> write(std::string_view data) {
    if (fd_ < 0) return output_detail::failure(path_, "cannot be written", EBADF);
    if (!output_detail::write_all(fd_, data)) {
      const int e = errno;
      discard();
      return output_detail::failure(path_, "cannot be written", e);
    }
    return std::nullopt;
  }

  /// Makes the output final: fsync, close and rename for a temporary beside its target; close
  /// (after copying a staged temporary) for an output written in place.
  [[nodiscard]] std::optional<std::string> commit() {
    using namespace output_detail;
    if (fd_ < 0) return failure(path_, "cannot be written", EBADF);
    if (target_.kind == Kind::in_place) {
      if (!temp_.empty()) {  // staged: copy the temporary's bytes into the target
        const int out = open_in_place(target_);
        if (out < 0) return fail_now("cannot be opened for writing");
        char buf[1 << 16];
        off_t at = 0;
        while (true) {
          const ssize_t n = ::pread(fd_, buf, sizeof buf, at);
          if (n < 0 && errno == EINTR) continue;
          if (n < 0) {
            const int e = errno;
            ::close(out);
            errno = e;
            return fail_now("cannot be read back");
          }
          if (n == 0) break;
          if (!write_all(out, std::string_view(buf, static_cast<std::size_t>(n)))) {
            const int e = errno;
            ::close(out);
            errno = e;
            return fail_now("cannot be written");
          }
          at += n;
        }
        if (::close(out) != 0) return fail_now("cannot be written");
        discard();
        return std::nullopt;
      }
      const int fd = std::exchange(fd_, -1);
      if (::close(fd) != 0) return failure(path_, "cannot be written", errno);
      return std::nullopt;
    }
    if (::fsync(fd_) != 0) return fail_now("cannot be written (fsync)");
    const int fd = std::exchange(fd_, -1);
    if (::close(fd) != 0) return fail_now("cannot be written (close)");
    if (::rename(temp_.c_str(), target_.file.c_str()) != 0) return fail_now("cannot be replaced");
    unregister_temporary(std::exchange(slot_, -1));
    temp_.clear();
    // The rename is durable once the directory is: best effort.
    const std::size_t slash = target_.file.rfind('/');
    const std::string dir = slash == std::string::npos ? std::string(".") : target_.file.substr(0, slash + 1);
    if (const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); dfd >= 0) {
      (void)::fsync(dfd);
      ::close(dfd);
    }
    return std::nullopt;
  }

 private:
  std::optional<std::string> start(const std::string& path, bool staged) {
    using namespace output_detail;
    discard();
    path_ = path;
    if (auto e = resolve(path, target_)) return e;
    if (target_.kind == Kind::in_place && !staged) {
      fd_ = open_in_place(target_);
      if (fd_ < 0) return failure(path_, "cannot be opened for writing", errno);
      return std::nullopt;
    }
    if (target_.kind == Kind::regular && ::access(target_.file.c_str(), W_OK) != 0)
      return failure(path_, "cannot be written", errno);
    std::string tmpl;
    if (target_.kind == Kind::in_place) {
      std::error_code ec;
      const auto dir = std::filesystem::temp_directory_path(ec);
      tmpl = (ec ? std::string("/tmp") : dir.string()) + "/magctl-output.tmp.XXXXXX";
    } else {
      tmpl = target_.file + ".tmp.XXXXXX";
    }
    // Registered before it exists, so a signal between mkstemp and the table finds it.
    slot_ = register_temporary(tmpl);
    const int fd = ::mkstemp(tmpl.data());
    if (fd < 0) {
      const int e = errno;
      unregister_temporary(std::exchange(slot_, -1));
      return failure(path_, "cannot be written", e);
    }
    if (slot_ >= 0) {  // the XXXXXX filled in; not read by the handler meanwhile
      temp_state[std::size_t(slot_)].store(slot_filling, std::memory_order_release);
      std::memcpy(temp_paths[slot_], tmpl.c_str(), tmpl.size() + 1);
      temp_state[std::size_t(slot_)].store(slot_live, std::memory_order_release);
    }
    fd_ = fd;
    temp_ = tmpl;
    if (target_.kind != Kind::in_place) {
      const bool existed = target_.kind == Kind::regular;
      if (existed) (void)::fchown(fd_, target_.uid, target_.gid);  // where allowed; the mode matters more
      if (::fchmod(fd_, existed ? target_.mode : new_file_mode()) != 0) return fail_now("cannot be written");
    }
    return std::nullopt;
  }

  /// The message for errno now, after removing the temporary.
  std::string fail_now(std::string_view what) {
    const int e = errno;
    discard();
    return output_detail::failure(path_, what, e);
  }

  void discard() noexcept {
    if (fd_ >= 0) ::close(std::exchange(fd_, -1));
    if (!temp_.empty()) {
      ::unlink(temp_.c_str());
      temp_.clear();
    }
    output_detail::unregister_temporary(std::exchange(slot_, -1));
  }

  std::string path_, temp_;
  output_detail::Target target_;
  int fd_ = -1;
  int slot_ = -1;
};

/// A scratch file in the temporary directory ($TMPDIR, else /tmp) holding `content`, for a
/// helper program to read by name (gnuplot's data and script); removed by the destructor and,
/// like an output's temporary, on SIGINT, SIGTERM and SIGHUP.
class ScratchFile {
 public:
  ScratchFile() = default;
  ScratchFile(const ScratchFile&) = delete;
  ScratchFile& operator=(const ScratchFile&) = delete;
  ~ScratchFile() { remove(); }

  [[nodiscard]] std::optional<std::string> create(std::string_view content) {
    using namespace output_detail;
    remove();
    std::error_code ec;
    const auto dir = std::filesystem::temp_directory_path(ec);
    std::string tmpl = (ec ? std::string("/tmp") : dir.string()) + "/magctl-scratch.tmp.XXXXXX";
    slot_ = register_temporary(tmpl);
    const int fd = ::mkstemp(tmpl.data());
    if (fd < 0) {
      const int e = errno;
      unregister_temporary(std::exchange(slot_, -1));
      return failure(tmpl, "cannot be created", e);
    }
    if (slot_ >= 0) {
      temp_state[std::size_t(slot_)].store(slot_filling, std::memory_order_release);
      std::memcpy(temp_paths[slot_], tmpl.c_str(), tmpl.size() + 1);
      temp_state[std::size_t(slot_)].store(slot_live, std::memory_order_release);
    }
    path_ = tmpl;
    const bool wrote = write_all(fd, content);
    const int write_errno = errno;
    const bool closed = ::close(fd) == 0;
    if (!wrote || !closed) {
      const int e = !wrote ? write_errno : errno;
      remove();
      return failure(tmpl, "cannot be written", e);
    }
    return std::nullopt;
  }

  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  void remove() noexcept {
    if (!path_.empty()) ::unlink(path_.c_str());
    path_.clear();
    output_detail::unregister_temporary(std::exchange(slot_, -1));
  }
  std::string path_;
  int slot_ = -1;
};

/// Writes `content` to `path`: a regular file (or a new path) is replaced atomically (write
/// PATH.tmp.XXXXXX in the same directory with mkstemp, fsync, rename), keeping the existing
/// file's mode (new files: 0666 & ~umask); an existing output that is not a regular file (FIFO,
/// character device such as /dev/stdout or /dev/null, socket) is written in place, never
/// replaced; a symlink is followed (its target is written by the same rules, the link stays); a
/// directory is refused. Any failure (open, short write, ENOSPC as on /dev/full, fsync, close,
/// rename) returns an error message naming the path and strerror; the temporary is removed.
/// Returns std::nullopt on success.
[[nodiscard]] inline std::optional<std::string> write_output_file(const std::string& path, std::string_view content) {
  OutputFile f;
  if (auto e = f.open(path)) return e;
  if (auto e = f.write(content)) return e;
  return f.commit();
}

/// What a tool can check before a long run, so that a path it cannot write is refused at once:
/// not a directory, its directory exists and is writable (a regular or new file), or it can
/// be written in place. A FIFO is not opened (that would wait for its reader).
[[nodiscard]] inline std::optional<std::string> check_output_path(const std::string& path) {
  using namespace output_detail;
  Target t;
  if (auto e = resolve(path, t)) return e;
  if (t.kind == Kind::in_place) {
    if (::access(t.file.c_str(), W_OK) != 0) return failure(path, "cannot be written", errno);
    return std::nullopt;
  }
  const std::size_t slash = t.file.rfind('/');
  const std::string dir = slash == std::string::npos ? std::string(".") : t.file.substr(0, slash + 1);
  struct stat st{};
  if (::stat(dir.c_str(), &st) != 0) return failure(path, "cannot be written", errno);
  if (!S_ISDIR(st.st_mode)) return failure(path, "cannot be written", ENOTDIR);
  if (::access(dir.c_str(), W_OK | X_OK) != 0) return failure(path, "cannot be written", errno);
  if (t.kind == Kind::regular && ::access(t.file.c_str(), W_OK) != 0) return failure(path, "cannot be written", errno);
  return std::nullopt;
}

/// A path and the option that named it, for `check_distinct_paths`.
struct NamedPath {
  std::string option;
  std::string path;
};

namespace output_detail {

/// Identity of the file a path names: device and inode when it exists; else its symlinks
/// followed and its (existing) directory made canonical, else lexically normalised absolute.
struct FileKey {
  bool exists = false;
  dev_t dev = 0;
  ino_t ino = 0;
  std::string name;
  friend bool operator==(const FileKey& a, const FileKey& b) {
    if (a.exists != b.exists) return false;
    return a.exists ? a.dev == b.dev && a.ino == b.ino : a.name == b.name;
  }
};

inline FileKey file_key(const std::string& path) {
  namespace fs = std::filesystem;
  FileKey k;
  struct stat st{};
  if (::stat(path.c_str(), &st) == 0) {
    k.exists = true;
    k.dev = st.st_dev;
    k.ino = st.st_ino;
    return k;
  }
  Target t;
  const std::string followed = resolve(path, t) ? path : t.file;
  std::error_code ec;
  fs::path p = fs::absolute(fs::path(followed), ec);
  if (ec) p = fs::path(followed);
  p = p.lexically_normal();
  if (p.has_parent_path()) {
    const fs::path dir = fs::canonical(p.parent_path(), ec);
    if (!ec) p = dir / p.filename();
  }
  k.name = p.string();
  return k;
}

inline std::string same_file_message(const NamedPath& a, const NamedPath& b) {
  if (a.path == b.path) return a.option + " and " + b.option + " name the same file " + a.path;
  return a.option + " " + a.path + " and " + b.option + " " + b.path + " name the same file";
}

}  // namespace output_detail

/// Usage checks before anything is written: two outputs naming the same file, or an output
/// naming an input (compared by device+inode when they exist, else by the lexically normalised
/// absolute path) → an error message naming both options ("--trace and --plot name the same
/// file x.csv"). Entries with an empty path (an option not given) are skipped.
[[nodiscard]] inline std::optional<std::string> check_distinct_paths(std::span<const NamedPath> inputs,
                                                                     std::span<const NamedPath> outputs) {
  using output_detail::file_key;
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    if (outputs[i].path.empty()) continue;
    const auto key = file_key(outputs[i].path);
    for (std::size_t j = 0; j < i; ++j)
      if (!outputs[j].path.empty() && file_key(outputs[j].path) == key)
        return output_detail::same_file_message(outputs[j], outputs[i]);
    for (const NamedPath& in : inputs)
      if (!in.path.empty() && file_key(in.path) == key) return output_detail::same_file_message(outputs[i], in);
  }
  return std::nullopt;
}

/// Flushes and checks a stream the tool printed its results to (stdout): false when it failed
/// (so `tool --json > /dev/full` exits non-zero). For std::cout, C's stdout is flushed too.
[[nodiscard]] inline bool flush_ok(std::ostream& out) {
  out.flush();
  bool ok = !out.fail();
  if (out.rdbuf() == std::cout.rdbuf()) ok = std::fflush(stdout) == 0 && std::ferror(stdout) == 0 && ok;
  return ok;
}

}  // namespace magctl::tools
