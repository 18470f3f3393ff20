// The documentation against the code it describes, so the two cannot drift apart:
// every key the scene loader accepts is in docs/scene-format.md, every option the command
// parses too, and the relative links of README.md and docs/*.md lead to files that exist.
//
// The loader's keys are read from src/io/scene.cpp itself: each `r.object(value, pointer,
// {{"key", ...}})` call names the keys that object may hold (the Keys list; a second list
// there, of keys refused until a later issue, is not accepted and not read). A key counts as
// documented when docs/scene-format.md writes it as "key" or `key`.
#include <gtest/gtest.h>

#include <cctype>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

const fs::path kSource = PBDEFORM_SOURCE_DIR;

std::string read_text(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// C++ source as tokens: string literals (their contents, escapes kept as written), single
// punctuation characters, and words; comments and character literals dropped. Enough of
// the language for reading argument lists, not a compiler.
struct Token {
    enum Kind { string, punct, word } kind;
    std::string text;
    int line;
};

std::vector<Token> tokenize(const std::string& s) {
    std::vector<Token> out;
    int line = 1;
    std::size_t i = 0;
    const std::size_t n = s.size();
    const auto newlines = [&](std::size_t from, std::size_t to) {
        for (std::size_t k = from; k < to && k < n; ++k) line += s[k] == '\n';
    };
    while (i < n) {
        const char c = s[i];
        if (c == '\n') {
            ++line, ++i;
        } else if (std::isspace(static_cast<unsigned char>(c))) {
            ++i;
        } else if (c == '/' && i + 1 < n && s[i + 1] == '/') {
            while (i < n && s[i] != '\n') ++i;
        } else if (c == '/' && i + 1 < n && s[i + 1] == '*') {
            const std::size_t end = s.find("*/", i + 2);
            const std::size_t stop = end == std::string::npos ? n : end + 2;
            newlines(i, stop);
            i = stop;
        } else if (c == 'R' && i + 1 < n && s[i + 1] == '"') {
            // R"delim( ... )delim"
            const std::size_t open = s.find('(', i + 2);
            if (open == std::string::npos) break;
            const std::string close = ")" + s.substr(i + 2, open - i - 2) + "\"";
            const std::size_t end = s.find(close, open + 1);
            const std::size_t stop = end == std::string::npos ? n : end + close.size();
            out.push_back({Token::string, s.substr(open + 1, (end == std::string::npos ? n : end) - open - 1), line});
            newlines(i, stop);
            i = stop;
        } else if (c == '"' || c == '\'') {
            std::size_t k = i + 1;
            while (k < n && s[k] != c && s[k] != '\n') k += s[k] == '\\' ? 2 : 1;
            if (c == '"') out.push_back({Token::string, s.substr(i + 1, k - i - 1), line});
            i = k + 1;
        } else if (std::isalnum(static_cast<unsigned char>(c)) || c == '_') {
            std::size_t k = i;
            while (k < n && (std::isalnum(static_cast<unsigned char>(s[k])) || s[k] == '_')) ++k;
            out.push_back({Token::word, s.substr(i, k - i), line});
            i = k;
        } else {
            out.push_back({Token::punct, std::string(1, c), line});
            ++i;
        }
    }
    return out;
}

bool is(const Token& t, const char* punct) { return t.kind == Token::punct && t.text == punct; }

// One key list of the loader: the line of its object() call and its keys in order.
struct KeyList {
    int line;
    std::vector<std::string> keys;
};

// Every `.object(` or `->object(` call's key list: the call's third argument is a braced
// Keys {allowed, later}; `allowed` is its first braced list of string literals. A call
// whose third argument is not written out that way is reported in `unreadable` (the scan
// would miss its keys) with its line.
std::vector<KeyList> loader_key_lists(const std::string& source, std::vector<int>& unreadable) {
    const std::vector<Token> t = tokenize(source);
    std::vector<KeyList> lists;
    for (std::size_t i = 1; i + 1 < t.size(); ++i) {
        if (!(t[i].kind == Token::word && t[i].text == "object" && is(t[i + 1], "("))) continue;
        const bool member_call = is(t[i - 1], ".") || (i >= 2 && is(t[i - 1], ">") && is(t[i - 2], "-"));
        if (!member_call) continue;  // the definition, or something else named object
        // The third argument: after the second comma at the call's own depth.
        std::size_t k = i + 2;
        int depth = 0, commas = 0;
        for (; k < t.size(); ++k) {
            if (is(t[k], "(") || is(t[k], "{") || is(t[k], "[")) ++depth;
            else if (is(t[k], ")") || is(t[k], "}") || is(t[k], "]")) {
                if (depth == 0) break;
                --depth;
            } else if (is(t[k], ",") && depth == 0 && ++commas == 2) {
                ++k;
                break;
            }
        }
        if (commas != 2 || k + 1 >= t.size() || !is(t[k], "{") || !is(t[k + 1], "{")) {
            unreadable.push_back(t[i].line);
            continue;
        }
        KeyList list{t[i].line, {}};
        bool closed = false;
        for (std::size_t j = k + 2; j < t.size(); ++j) {
            if (is(t[j], "}")) {
                closed = true;
                break;
            }
            if (t[j].kind == Token::string) list.keys.push_back(t[j].text);
            else if (!is(t[j], ",")) break;  // anything but "a", "b", ... : not a plain list
        }
        if (!closed || list.keys.empty()) unreadable.push_back(t[i].line);
        else lists.push_back(std::move(list));
    }
    return lists;
}

bool documented(const std::string& doc, const std::string& key) {
    return doc.find('"' + key + '"') != std::string::npos || doc.find('`' + key + '`') != std::string::npos;
}

TEST(Docs, KeyScanReadsEveryFormOfKeyList) {
    const std::string snippet = R"cpp(
        bool object(const json& v, const std::string& ptr, const Keys& keys) { return true; }
        void f(Reader& r, Reader* q) {
            // r.object(v, p, {{"commented_out"}})
            /* r.object(v, p, {{"also_commented"}}) */
            if (!r.object(v, ptr, {{"dt", "substeps"}})) return;
            if (!r.object(x["a(b"], child(p, "x,y"), {{"name", "lattice",
                                                       "particles"}})) return;
            q->object(x, p, {{"min"}, {{"later_key", "issue 9"}}});
            r.object(x, p, some_keys);
            std::string s = "r.object(v, p, {{\"in_a_string\"}})";
        }
    )cpp";
    std::vector<int> unreadable;
    const std::vector<KeyList> lists = loader_key_lists(snippet, unreadable);
    ASSERT_EQ(lists.size(), 3u);
    EXPECT_EQ(lists[0].keys, (std::vector<std::string>{"dt", "substeps"}));
    EXPECT_EQ(lists[1].keys, (std::vector<std::string>{"name", "lattice", "particles"}));
    EXPECT_EQ(lists[1].line, 7);
    EXPECT_EQ(lists[2].keys, (std::vector<std::string>{"min"}));  // not the later key
    EXPECT_EQ(unreadable, (std::vector<int>{10}));                 // a named Keys: cannot be read
}

TEST(Docs, SceneFormatDocumentsEveryLoaderKey) {
    const fs::path loader = kSource / "src/io/scene.cpp", doc_file = kSource / "docs/scene-format.md";
    const std::string source = read_text(loader), doc = read_text(doc_file);
    ASSERT_FALSE(source.empty()) << "cannot read " << loader;
    ASSERT_FALSE(doc.empty()) << "cannot read " << doc_file;

    std::vector<int> unreadable;
    const std::vector<KeyList> lists = loader_key_lists(source, unreadable);
    for (int line : unreadable)
        ADD_FAILURE() << loader.string() << ":" << line
                      << ": an object() call whose keys this test cannot read; write them out as {{\"a\", \"b\", ...}}";
    // The loader reads a dozen kinds of object (top level, solver, body, lattice, links,
    // colliders, ...): far fewer lists means the scan lost its way, not that keys went.
    EXPECT_GE(lists.size(), 15u) << "found only " << lists.size() << " key lists in " << loader.string();

    std::map<std::string, std::vector<int>> missing;  // key -> the lines that accept it
    std::set<std::string> all;
    for (const KeyList& l : lists)
        for (const std::string& key : l.keys) {
            all.insert(key);
            if (!documented(doc, key)) missing[key].push_back(l.line);
        }
    EXPECT_GE(all.size(), 60u) << "found only " << all.size() << " distinct keys";
    for (const auto& [key, lines] : missing) {
        std::string where;
        for (int line : lines) where += (where.empty() ? "" : ", ") + std::to_string(line);
        ADD_FAILURE() << "key \"" << key << "\" (accepted at src/io/scene.cpp:" << where
                      << ") is not in docs/scene-format.md as \"" << key << "\" or `" << key << "`";
    }
}

// Every option the command's subcommands parse: a string literal that is exactly "--name".
TEST(Docs, SceneFormatDocumentsEveryCommandOption) {
    const std::string doc = read_text(kSource / "docs/scene-format.md");
    ASSERT_FALSE(doc.empty());
    const std::regex option("--[a-z][a-z0-9-]*");
    std::map<std::string, std::string> options;  // option -> where
    for (const char* file : {"apps/cli/main.cpp", "apps/cli/render_cmd.cpp", "apps/cli/plot_cmd.cpp"}) {
        const std::string source = read_text(kSource / file);
        ASSERT_FALSE(source.empty()) << "cannot read " << file;
        for (const Token& t : tokenize(source))
            if (t.kind == Token::string && std::regex_match(t.text, option)) options.emplace(t.text, std::string(file) + ":" + std::to_string(t.line));
    }
    EXPECT_GE(options.size(), 10u);
    for (const auto& [name, where] : options) {
        // As a whole word: "--obj-every" is not documented by "--obj-every-other".
        const std::regex word(name + "(?![a-z0-9-])");
        EXPECT_TRUE(std::regex_search(doc, word)) << "option " << name << " (" << where << ") is not in docs/scene-format.md";
    }
}

// Links like [text](docs/design.md) or [text](../README.md#section) in README.md and
// docs/*.md point at files of the repository.
TEST(Docs, RelativeLinksLeadToFiles) {
    std::vector<fs::path> pages = {kSource / "README.md"};
    for (const auto& e : fs::directory_iterator(kSource / "docs"))
        if (e.path().extension() == ".md") pages.push_back(e.path());
    const std::regex link(R"(\]\(([^)\s]+)\))");
    int checked = 0;
    for (const fs::path& page : pages) {
        const std::string text = read_text(page);
        for (auto it = std::sregex_iterator(text.begin(), text.end(), link); it != std::sregex_iterator(); ++it) {
            std::string target = (*it)[1].str();
            if (target.find("://") != std::string::npos || target.rfind("mailto:", 0) == 0 || target[0] == '#') continue;
            target = target.substr(0, target.find('#'));
            ++checked;
            EXPECT_TRUE(fs::exists(page.parent_path() / target))
                << page.filename().string() << " links to " << target << ", which does not exist";
        }
    }
    EXPECT_GT(checked, 0) << "no relative links found in README.md and docs/*.md";
}

}  // namespace
