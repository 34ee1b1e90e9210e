// Output files are replaced whole or not at all: bytes go to a temporary file
// beside the target, which is renamed over it only once everything is written.
// A failed or interrupted write leaves an existing file as it was.
#pragma once

#include <string>
#include <string_view>

namespace canopy {

// Writes `bytes` to `path` atomically (same-directory temporary, then
// rename). Throws InputError naming the file and the reason.
void write_file_atomically(const std::string& path, std::string_view bytes);

// Throws InputError unless `path` could be written: its folder exists and is
// a writable folder, and `path` itself is not a folder. Called before long
// work so that a typo in --out fails at once, not after the render.
void check_output_path(const std::string& path, const char* what);

}  // namespace canopy
