// What `pbdeform run` writes, and how: every output goes to a temporary name in
// its own folder and is renamed into place only when complete, every write is checked, and
// SIGINT / SIGTERM ask the run to stop at the end of a frame rather than kill it mid-file.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>
#include <vector>

#include "pbdeform/scene.h"

namespace pbdeform::cli {

// A message part as one line of valid UTF-8, as the scene loader writes its messages.
inline std::string printable(std::string_view s) { return io::printable(s); }
inline std::string printable(const std::string& s) { return printable(std::string_view(s)); }
inline std::string printable(const char* s) { return printable(std::string_view(s)); }
template <class Path, class = std::enable_if_t<std::is_same_v<Path, std::filesystem::path>>>
std::string printable(const Path& p) {
    return printable(std::string_view(p.native()));
}

// ---- Stopping at the end of a frame ----

inline volatile std::sig_atomic_t g_stop_signal = 0;

inline void on_stop_signal(int sig) {
    if (g_stop_signal != 0) {
        // A second signal: the user means it. Temporary files stay behind; the outputs under
        // their own names are the previous run's or complete.
        std::signal(sig, SIG_DFL);
        std::raise(sig);
        return;
    }
    g_stop_signal = sig;
}

// SIGINT and SIGTERM set g_stop_signal; the run stops at the end of its frame.
inline void stop_at_end_of_frame_on_signals() {
    struct sigaction sa {};
    sa.sa_handler = &on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
}

// ---- Files written whole or not at all ----

// A file written to a temporary name beside `target` (".NAME.tmp-PID") and renamed onto
// it by commit(), so `target` is always either what was there before or complete. A target
// that exists and is not a regular file (/dev/null, /dev/full, a FIFO) is written directly.
// Every write is checked; the first failure is kept (error()) and later writes do nothing.
class AtomicFile {
public:
    AtomicFile() = default;
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;
    ~AtomicFile() { abandon(); }

    static std::filesystem::path temp_name(const std::filesystem::path& target) {
        return target.parent_path() / ("." + target.filename().string() + ".tmp-" + std::to_string(::getpid()));
    }

    bool open(const std::filesystem::path& target) {
        abandon();
        target_ = target;
        error_.clear();
        struct stat st {};
        direct_ = ::stat(target.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode);
        if (::stat(target.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) return fail_with("it is a directory");
        temp_ = direct_ ? target : temp_name(target);
        if (!direct_) ::unlink(temp_.c_str());  // a stale one of an earlier process with this id
        // A FIFO without a reader would block the open: refused instead (ENXIO).
        fd_ = direct_ ? ::open(temp_.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC | O_NOCTTY | O_NONBLOCK)
                      : ::open(temp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC | O_NOFOLLOW, 0644);
        if (fd_ < 0) return fail_with(std::strerror(errno));
        if (direct_) ::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) & ~O_NONBLOCK);
        buffer_.clear();
        buffer_.reserve(kBuffer);
        return true;
    }
    bool is_open() const { return fd_ >= 0; }
    bool ok() const { return error_.empty(); }
    // "FILE: what went wrong", empty when nothing did.
    const std::string& error() const { return error_; }
    const std::filesystem::path& target() const { return target_; }

    bool write(std::string_view s) {
        if (!ok() || fd_ < 0) return false;
        if (buffer_.size() + s.size() > kBuffer && !flush()) return false;
        if (s.size() >= kBuffer) return write_all(s.data(), s.size());
        buffer_.append(s);
        return true;
    }
    bool write(const void* data, std::size_t n) { return write(std::string_view(static_cast<const char*>(data), n)); }

    // Writes what is buffered, syncs (when asked) and closes: the temporary file is complete.
    bool finish(bool sync = true) {
        if (fd_ < 0) return ok() && !temp_.empty();
        bool good = flush();
        if (good && sync && !direct_ && ::fsync(fd_) != 0) good = fail_with(std::strerror(errno));
        if (::close(fd_) != 0 && good) good = fail_with(std::strerror(errno));
        fd_ = -1;
        if (!good) abandon();
        return good;
    }
    // Renames the finished file onto the target.
    bool publish() {
        if (fd_ >= 0 || temp_.empty() || !ok()) return false;
        bool good = true;
        if (!direct_ && ::rename(temp_.c_str(), target_.c_str()) != 0) good = fail_with(std::strerror(errno));
        if (!good) ::unlink(temp_.c_str());
        temp_.clear();
        return good;
    }
    bool commit(bool sync = true) { return finish(sync) && publish(); }
    // Closes and removes the temporary file; the target stays as it was.
    void abandon() {
        if (fd_ >= 0) ::close(fd_);
        fd_ = -1;
        if (!temp_.empty() && !direct_) ::unlink(temp_.c_str());
        temp_.clear();
        buffer_.clear();
    }

private:
    static constexpr std::size_t kBuffer = 1 << 16;
    bool fail_with(const std::string& why) {
        if (error_.empty()) error_ = printable(target_) + ": " + why;
        return false;
    }
    bool write_all(const char* p, std::size_t n) {
        while (n > 0) {
            const ssize_t w = ::write(fd_, p, n);
            if (w < 0 && errno == EINTR) continue;
            if (w <= 0) return fail_with(w < 0 ? std::strerror(errno) : "nothing written");
            p += w;
            n -= std::size_t(w);
        }
        return true;
    }
    bool flush() {
        if (!ok()) return false;
        const bool good = write_all(buffer_.data(), buffer_.size());
        buffer_.clear();
        return good;
    }
    std::filesystem::path target_, temp_;
    std::string buffer_;
    std::string error_;
    int fd_ = -1;
    bool direct_ = false;
};

// Removes the temporary files (".NAME.tmp-PID") that processes no longer alive left in
// `dir` (a run killed with SIGKILL leaves them).
inline void remove_stale_temps(const std::filesystem::path& dir) {
    std::error_code ec;
    for (std::filesystem::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        const auto mark = name.rfind(".tmp-");
        if (name.empty() || name[0] != '.' || mark == std::string::npos) continue;
        const std::string pid = name.substr(mark + 5);
        if (pid.empty() || pid.find_first_not_of("0123456789") != std::string::npos || pid.size() > 9) continue;
        const pid_t p = pid_t(std::stol(pid));
        if (p == ::getpid() || (::kill(p, 0) != 0 && errno == ESRCH)) {
            std::error_code rec;
            std::filesystem::remove(it->path(), rec);
        }
    }
}

}  // namespace pbdeform::cli
