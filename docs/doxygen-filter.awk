# Turns the headers' plain // comments into Doxygen's, on the fly, line for line (so a
# warning's line number is the header's): the comment block that opens a file becomes the
# file's description (@file), a comment line before a declaration documents it (///), and a
# comment after code on the same line documents that line's member (///<).
function is_comment(s) { return s ~ /^[[:space:]]*\/\/([^\/!]|$)/ }
BEGIN { head = 1 }
{
    line = $0
    if (head && is_comment(line)) {
        sub(/\/\//, "///", line)
        if (!opened) { line = line " @file"; opened = 1 }
        print line; next
    }
    head = 0
    if (is_comment(line)) {
        # A comment-only line under the last line's comment after code continues that one.
        if (index(line, "//") == after) { sub(/\/\//, "///<", line); print line; next }
        after = 0
        sub(/\/\//, "///", line); print line; next
    }
    after = 0
    # After code, but not after a closing brace (the ends of namespaces), on a preprocessor
    # line or inside a string.
    if (line !~ /^[[:space:]]*(#|})/ && match(line, /[^[:space:]][[:space:]]+\/\/ /)) {
        code = substr(line, 1, RSTART + RLENGTH - 4)
        if (gsub(/"/, "\"", code) % 2 == 0) {
            after = length(code) + 1
            print code "///<" substr(line, RSTART + RLENGTH - 1); next
        }
    }
    print line
}
