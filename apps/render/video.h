// An H.264 video written through Debian's ffmpeg: frames are piped to it as raw RGBA, in
// the order given, so the video holds exactly the frames handed to add().
#pragma once

#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>

#include "image.h"

namespace pbdeform::render {

// The first executable `name` on PATH.
std::optional<std::filesystem::path> find_on_path(const std::string& name);

class VideoWriter {
public:
    VideoWriter() = default;
    VideoWriter(const VideoWriter&) = delete;
    VideoWriter& operator=(const VideoWriter&) = delete;
    ~VideoWriter();

    // Starts ffmpeg writing `file` at `fps`; false (with error()) when it cannot start.
    bool open(const std::filesystem::path& ffmpeg, const std::filesystem::path& file, int width, int height, double fps);
    // Every frame must have the size given to open().
    bool add(const image::Image& frame);
    // Waits for ffmpeg; false when it failed or a frame could not be handed over.
    bool close();
    bool is_open() const { return pipe_ != nullptr; }
    std::size_t frames() const { return frames_; }
    const std::string& error() const { return error_; }

private:
    std::FILE* pipe_ = nullptr;
    int width_ = 0, height_ = 0;
    std::size_t frames_ = 0;
    std::string error_;
};

}  // namespace pbdeform::render
