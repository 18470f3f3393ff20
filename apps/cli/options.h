// Command-line parsing for the pbdeform commands, on CLI11: every command builds a CLI::App
// whose options take their values as text, and checks them itself, so each bad value keeps
// the command's own one-line message and exit status 2. CLI11 gives the --help pages, the
// option grammar (--opt VALUE, --opt=VALUE) and the missing-value errors, mapped here to the
// message of the option that lacks its value.
#pragma once

#include <CLI/CLI.hpp>

#include <cctype>
#include <charconv>
#include <cstdio>
#include <functional>
#include <iostream>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <unistd.h>

namespace pbdeform::cli {

// Text for one option's bad or missing value, by its long name ("--out").
using NeedsMessages = std::map<std::string, std::string>;

// What parse_command found beyond the declared options: unknown options first, then
// extra positionals, in command-line order.
struct Extras {
    std::vector<std::string> unknown_options, positionals;
};

// Parses argv[2..] (argv[1] is the command's name). Returns an exit status when the
// command is done: 0 after printing --help, or bad(message)'s status for a missing value;
// nullopt to go on, with `extras` filled.
inline std::optional<int> parse_command(CLI::App& app, int argc, char** argv, const NeedsMessages& needs,
                                        const std::function<int(const std::string&)>& bad, Extras& extras) {
    app.allow_extras();
    std::vector<std::string> args;
    for (int i = argc - 1; i >= 2; --i) args.emplace_back(argv[i]);
    try {
        app.parse(args);
    } catch (const CLI::CallForHelp&) {
        std::cout << app.help();
        return 0;
    } catch (const CLI::ParseError& e) {
        // "--out: 1 required TEXT missing", "Expected exactly 2 arguments to --snapshot-at, got 1":
        // the option's name stands alone somewhere in the text.
        const std::string what = e.what();
        for (const auto& [name, message] : needs)
            for (std::size_t at = what.find(name); at != std::string::npos; at = what.find(name, at + 1)) {
                const std::size_t end = at + name.size();
                if (end == what.size() || !(std::isalnum(static_cast<unsigned char>(what[end])) || what[end] == '-')) return bad(message);
            }
        return bad(what);
    }
    for (const std::string& r : app.remaining()) {
        if (r.size() > 1 && r[0] == '-') extras.unknown_options.push_back(r);
        else extras.positionals.push_back(r);
    }
    return std::nullopt;
}

// A whole-string number, as std::from_chars reads it.
template <class T>
bool parse_number(const std::string& s, T& out) {
    auto r = std::from_chars(s.data(), s.data() + s.size(), out);
    return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

// Progress on stderr: a bar redrawn in place on a terminal, plain lines (every tenth of the
// run) in a log or pipe, where a carriage return would pile up.
class ProgressLine {
public:
    explicit ProgressLine(bool quiet) : quiet_(quiet), tty_(::isatty(2) == 1) {}
    bool tty() const { return tty_; }
    // fraction in [0, 1]; text follows the bar or the percentage.
    void show(double fraction, const std::string& text, bool last = false) {
        if (quiet_) return;
        const int percent = int(fraction * 100);
        if (tty_) {
            char bar[64];
            std::snprintf(bar, sizeof bar, "[%-30s] %3d%%", std::string(std::size_t(fraction * 30), '#').c_str(), percent);
            std::cerr << "\rpbdeform: " << bar << "  " << text << (last ? "\n" : "") << std::flush;
            return;
        }
        const int tenth = percent / 10;
        if (tenth <= shown_tenth_ && !last) return;
        if (last && shown_tenth_ >= 10) return;
        shown_tenth_ = last ? 10 : tenth;
        std::cerr << "pbdeform: " << (last ? 100 : tenth * 10) << "%  " << text << '\n';
    }

private:
    bool quiet_, tty_;
    int shown_tenth_ = -1;
};

}  // namespace pbdeform::cli
