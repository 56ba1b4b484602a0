#pragma once
// A file replaced in one step: written beside itself as NAME.tmp, synced, then renamed over NAME, so a reader or a
// crash only ever sees the old or the new text.
#include <string>

namespace hisc::capture {

// Throws hisc::Error naming the file.
void write_file_atomically(const std::string& path, const std::string& text);

// Free bytes for an unprivileged writer on the file system holding `path`; -1 when it cannot be read.
long long free_bytes(const std::string& path);

}  // namespace hisc::capture
