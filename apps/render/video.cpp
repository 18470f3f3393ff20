#include "video.h"

#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <string>

namespace pbdeform::render {

namespace {

std::string shell_quote(const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

}  // namespace

std::optional<std::filesystem::path> find_on_path(const std::string& name) {
    const char* path = std::getenv("PATH");
    if (!path) return std::nullopt;
    const std::string p = path;
    std::size_t start = 0;
    while (start <= p.size()) {
        std::size_t end = p.find(':', start);
        if (end == std::string::npos) end = p.size();
        const std::filesystem::path candidate = std::filesystem::path(p.substr(start, end - start)) / name;
        if (end > start && ::access(candidate.c_str(), X_OK) == 0) return candidate;
        start = end + 1;
    }
    return std::nullopt;
}

VideoWriter::~VideoWriter() {
    if (pipe_) close();
}

bool VideoWriter::open(const std::filesystem::path& ffmpeg, const std::filesystem::path& file, int width, int height, double fps) {
    width_ = width, height_ = height;
    // yuv420p (what players expect) needs even sizes: the pad adds a row or column.
    const std::string cmd = shell_quote(ffmpeg.string()) + " -y -loglevel error -f rawvideo -pix_fmt rgba -s " +
                            std::to_string(width) + "x" + std::to_string(height) + " -framerate " + std::to_string(fps) +
                            " -i - -vf " + shell_quote("pad=ceil(iw/2)*2:ceil(ih/2)*2") +
                            " -c:v libx264 -preset veryfast -crf 20 -pix_fmt yuv420p -movflags +faststart " +
                            shell_quote(file.string());
    // A dead ffmpeg must give a failed write, not end the process.
    std::signal(SIGPIPE, SIG_IGN);
    pipe_ = ::popen(cmd.c_str(), "w");
    if (!pipe_) error_ = "cannot start " + ffmpeg.string();
    return pipe_ != nullptr;
}

bool VideoWriter::add(const image::Image& frame) {
    if (!pipe_ || frame.width != width_ || frame.height != height_) return false;
    if (std::fwrite(frame.rgba.data(), 1, frame.rgba.size(), pipe_) != frame.rgba.size()) {
        error_ = "ffmpeg stopped taking frames";
        return false;
    }
    ++frames_;
    return true;
}

bool VideoWriter::close() {
    if (!pipe_) return error_.empty();
    const int status = ::pclose(pipe_);
    pipe_ = nullptr;
    if (status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        if (error_.empty()) error_ = "ffmpeg failed (exit status " + std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")";
        return false;
    }
    return error_.empty();
}

}  // namespace pbdeform::render
